// The nuScenes-C parameter set on the real nuScenes demo sweep (32 beams, ring ids in the file,
// intensity 0..255). The sweep has no lidarseg labels, so a geometric stand-in labelling is used
// (ground below z = -1.4 m, boxes of "car" near the sensor, "manmade" elsewhere).
#include <ATen/ATen.h>

#include <set>

#include "limoe/corrupt/beam_missing.h"
#include "limoe/corrupt/corruption_registry.h"
#include "limoe/corrupt/cross_sensor.h"
#include "limoe/corrupt/fog.h"
#include "limoe/data/label_map.h"
#include "limoe/data/point_file.h"
#include "tests/limoe/corrupt/corrupt_test_support.h"
#include "tests/support/fixtures.h"
#include "tests/support/tensor_values.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using namespace limoe::corrupt;  // NOLINT: test file

namespace {

limoe::data::Scan nuscenes_demo_scan(const limoe::data::LabelMap& lm) {
  const std::string path = limoe::test::fixture(
      "mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin").string();
  const at::Tensor raw = limoe::data::read_float_records(path, 5, "nuScenes lidar sweep");
  limoe::data::Scan s;
  s.points = raw.slice(1, 0, 4).contiguous();
  s.ring = raw.select(1, 4).to(at::kLong).contiguous();
  s.source = path;
  const at::Tensor x = raw.select(1, 0), y = raw.select(1, 1), z = raw.select(1, 2);
  s.labels = at::full({raw.size(0)}, lm.class_index("manmade"), at::kLong);
  s.labels.masked_fill_((x.abs() < 6) & (y.abs() < 3) & (z > -1.4), lm.class_index("car"));
  s.labels.masked_fill_(z < -1.4, lm.class_index("driveable_surface"));
  return s;
}

}  // namespace

TEST_CASE("nuScenes-C parameters on the real nuScenes sweep", "[corrupt][nuscenes]") {
  auto lm = std::make_shared<const limoe::data::LabelMap>(limoe::data::LabelMap::load("nuscenes"));
  auto ctx = CorruptionContext::nuscenes(lm);
  ctx.laser_calibration = limoe::test::hdl64_calibration();
  const limoe::data::Scan scan = nuscenes_demo_scan(*lm);
  REQUIRE(scan.num_points() == 34688);
  const std::vector<int64_t> rings = limoe::test::as_int64_vector(scan.ring);

  // Beam missing draws from 2..28 and removes exactly those rings.
  for (Severity sev : all_severities()) {
    const auto p = beam_missing_params(Benchmark::kNuScenesC, sev);
    const auto draws = beam_missing_draws(p, 4);
    const std::set<int64_t> dropped(draws.begin(), draws.end());
    const TrackedScan out = beam_missing(scan, sev, 4, ctx);
    int64_t expect = 0;
    for (int64_t r : rings) expect += dropped.count(r) ? 0 : 1;
    CHECK(out.scan.num_points() == expect);  // 1084 points per ring in this sweep
    CHECK(out.scan.num_points() == 34688 - 1084 * static_cast<int64_t>(dropped.size()));
  }
  // Cross-sensor: the 32-beam lists, then every 2nd point.
  for (Severity sev : all_severities()) {
    const auto& beams = cross_sensor_beams(Benchmark::kNuScenesC, sev);
    const TrackedScan out = cross_sensor(scan, sev, 0, ctx);
    const int64_t survivors = 34688 - 1084 * static_cast<int64_t>(beams.size());
    CHECK(out.scan.num_points() == (survivors + 1) / 2);
    for (int64_t r : limoe::test::as_int64_vector(out.scan.ring)) CHECK(std::find(beams.begin(), beams.end(), r) == beams.end());
  }
  // Crosstalk: int(0.03·N) points at light.
  const TrackedScan ct = apply_corruption_tracked("crosstalk", scan, Severity::kLight, 2, ctx);
  CHECK(ct.moved.sum().item<int64_t>() == static_cast<int64_t>(0.03 * 34688));
  // Fog rounds the hard step for the 0..255 intensities.
  FogParams fp = fog_params(Benchmark::kNuScenesC, Severity::kModerate);
  fp.alphas = {0.02};
  const TrackedScan fog_out = fog_with(scan, fp, 3, ctx);
  const at::Tensor kept = ~fog_out.moved;
  const at::Tensor inten = fog_out.scan.points.select(1, 3).masked_select(kept);
  CHECK(at::equal(inten, inten.round()));
  // Every setting runs and gives a valid scan with ignore = 16 on moved points.
  for (const std::string& name : corruption_names())
    for (Severity sev : all_severities()) {
      INFO(name << " " << severity_name(sev));
      const TrackedScan t = apply_corruption_tracked(name, scan, sev, 8, ctx);
      REQUIRE_NOTHROW(limoe::data::validate_scan(t.scan, lm->num_classes()));
      CHECK((t.scan.labels.masked_select(t.moved) == 16).all().item<bool>());
      // Intensities stay on the sensor scale, except fog's backscatter (Robo3D leaves it unclipped)
      // and crosstalk's additive noise.
      if (name != "fog" && name != "crosstalk") CHECK(t.scan.points.select(1, 3).max().item<float>() <= 255.0f);
    }
}

// The synthetic world on disk: written in the SemanticKITTI and nuScenes layouts and read back
// through the real readers, which must give back exactly what generate() gives in memory, and
// LiDAR points that land on their class in the masks (nuScenes: through the ego-motion chain).
#include <ATen/ATen.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "limoe/data/kitti_reader.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/rigid_transform.h"
#include "limoe/data/synthetic/classes.h"
#include "limoe/data/synthetic/world.h"
#include "limoe/io/atomic_file.h"
#include "tests/limoe/data/test_synthetic_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
namespace syn = limoe::data::synthetic;
using limoe::data::Scan;
using limoe::data::SyntheticOptions;
using limoe::data::SyntheticWorld;

double max_abs_diff(const std::array<double, 16>& a, const std::array<double, 16>& b) {
  double m = 0;
  for (size_t i = 0; i < 16; ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

void check_same_cameras(const Scan& read, const Scan& made) {
  REQUIRE(read.cameras.size() == made.cameras.size());
  for (size_t c = 0; c < read.cameras.size(); ++c) {
    const auto& r = read.cameras[c];
    const auto& m = made.cameras[c];
    CHECK(r.name == m.name);
    CHECK(at::equal(r.image, m.image));
    REQUIRE(r.class_mask.defined());
    CHECK(at::equal(r.class_mask, m.class_mask));
    for (size_t k = 0; k < 9; ++k) CHECK(r.intrinsics[k] == Approx(m.intrinsics[k]).margin(1e-9));
    CHECK(max_abs_diff(r.lidar_to_cam, m.lidar_to_cam) < 1e-6);
  }
}

// A scan read back from a layout equals the generated one: points, labels, rings and cameras.
void check_same_scan(const Scan& read, const Scan& made) {
  REQUIRE(read.num_points() == made.num_points());
  CHECK(at::equal(read.points, made.points));
  CHECK(at::equal(read.labels, made.labels));
  CHECK(at::equal(read.ring, made.ring));
  check_same_cameras(read, made);
}

}  // namespace

TEST_CASE("synthetic KITTI layout reads back through KittiDataset", "[data][synthetic][kitti]") {
  const fs::path root = limoe::test::scratch_dir("synthetic_kitti");
  SyntheticOptions o = SyntheticOptions::from_preset("kitti-like");
  o.seed = 21;
  o.scans_per_scene = 2;
  std::vector<std::pair<int64_t, int64_t>> calls;
  limoe::data::write_kitti_layout(o, root.string(), 3, "04", [&](int64_t d, int64_t t) { calls.emplace_back(d, t); });
  CHECK(calls == std::vector<std::pair<int64_t, int64_t>>{{1, 3}, {2, 3}, {3, 3}});
  const fs::path seq = root / "sequences" / "04";
  for (const char* f : {"velodyne/000002.bin", "labels/000002.label", "image_2/000002.png", "image_2/000002.mask.png",
                        "calib.txt"})
    CHECK(fs::exists(seq / f));
  for (const auto& e : fs::recursive_directory_iterator(root))  // atomic writes leave no temporaries
    CHECK(e.path().string().find(".tmp") == std::string::npos);

  limoe::data::KittiOptions ko;
  ko.root = root.string();
  ko.label_map = "synthetic";
  ko.cameras = {"image_2"};
  ko.recover_rings = true;
  ko.num_rings = o.beams;
  const limoe::data::KittiDataset ds(ko);
  REQUIRE(ds.size() == 3);
  CHECK(ds.id(1) == "04/000001");
  const SyntheticWorld world(o);
  for (size_t i = 0; i < ds.size(); ++i) {
    const Scan r = ds.get(i);
    const Scan m = world.generate(static_cast<int64_t>(i));
    // Rings included: the scan runs ring by ring, top beam first, as the HDL-64E, so Robo3D's ring
    // recovery finds every ring.
    check_same_scan(r, m);
    const auto a = limoe::test::mask_agreement(r.points, r.labels, r.cameras[0], r.cameras[0].lidar_to_cam);
    INFO("scan " << i << ": " << a.agree << " / " << a.projected);
    CHECK(a.projected > 5000);
    CHECK(a.rate() >= 0.95);
  }
  // Raw ids in the low 16 bits, instance ids in the high 16 bits for things only.
  const std::string bytes = limoe::io::read_file((seq / "labels" / "000000.label").string());
  const limoe::data::SyntheticFrame f = world.generate_frame(0);
  REQUIRE(bytes.size() == f.raw_labels.size() * 4);
  const auto* words = reinterpret_cast<const uint32_t*>(bytes.data());
  int64_t things = 0;
  for (size_t p = 0; p < f.raw_labels.size(); ++p) {
    REQUIRE((words[p] & 0xFFFF) == f.raw_labels[p]);
    const bool thing = syn::raw_class_info(f.raw_labels[p]).thing;
    things += thing;
    CHECK((thing ? (words[p] >> 16) > 0 : (words[p] >> 16) == 0));
  }
  CHECK(things > 100);
  CHECK_THROWS_WITH(limoe::data::write_kitti_layout([&] { auto x = o; x.num_cameras = 2; return x; }(), root.string(), 1),
                    Catch::Contains("num_cameras"));
}

TEST_CASE("synthetic nuScenes layout reads back through NuScenesDataset with a moving ego", "[data][synthetic][nuscenes]") {
  const fs::path root = limoe::test::scratch_dir("synthetic_nuscenes");
  SyntheticOptions o = SyntheticOptions::from_preset("nuscenes-like");
  o.seed = 8;
  o.num_cameras = 3;
  o.scans_per_scene = 2;
  limoe::data::write_nuscenes_layout(o, root.string(), 3);

  limoe::data::NuScenesOptions no;
  no.root = root.string();
  no.label_map = "synthetic";
  no.cameras = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT"};
  const limoe::data::NuScenesDataset ds(no);
  REQUIRE(ds.size() == 3);
  const SyntheticWorld world(o);
  const auto& t = ds.tables();
  double full_rate_sum = 0, naive_rate_sum = 0;
  for (size_t i = 0; i < ds.size(); ++i) {
    const Scan r = ds.get(i);
    const Scan m = world.generate(static_cast<int64_t>(i));
    check_same_scan(r, m);
    REQUIRE(r.ego_pose.has_value());
    CHECK(max_abs_diff(*r.ego_pose, *m.ego_pose) < 1e-6);

    const auto& keys = t.keyframes(ds.id(i));
    const auto& lidar = t.sample_data(keys.at("LIDAR_TOP"));
    // The LiDAR is mounted with a real rotation (x right, y forward) and translation.
    const auto l2e = t.sensor_to_ego(lidar);
    CHECK(l2e[1] > 0.99);
    CHECK(l2e[11] == Approx(o.lidar_height));
    int64_t projected = 0, agree = 0, naive_projected = 0, naive_agree = 0;
    for (size_t c = 0; c < r.cameras.size(); ++c) {
      const auto& cam_sd = t.sample_data(keys.at(r.cameras[c].name));
      const double dt_ms = (cam_sd.timestamp - lidar.timestamp) / 1000.0;
      CHECK(std::abs(dt_ms) >= 8);
      CHECK(std::abs(dt_ms) <= 50);
      const auto a = limoe::test::mask_agreement(r.points, r.labels, r.cameras[c], r.cameras[c].lidar_to_cam);
      INFO("scan " << i << " " << r.cameras[c].name << ": " << a.agree << " / " << a.projected);
      CHECK(a.rate() >= 0.90);
      if (c == 0) CHECK(a.rate() >= 0.95);
      projected += a.projected;
      agree += a.agree;
      // Skipping the ego-pose hop (inv(cam2ego) * lidar2ego) must project worse (docs/formats.md 2.5).
      const auto naive = limoe::data::mat4_mul(limoe::data::rigid_inverse(t.sensor_to_ego(cam_sd)), l2e);
      const auto b = limoe::test::mask_agreement(r.points, r.labels, r.cameras[c], naive);
      naive_projected += b.projected;
      naive_agree += b.agree;
    }
    const double rate = static_cast<double>(agree) / static_cast<double>(projected);
    INFO("scan " << i << " all cameras: " << agree << " / " << projected);
    CHECK(rate >= 0.95);
    full_rate_sum += rate;
    naive_rate_sum += static_cast<double>(naive_agree) / static_cast<double>(naive_projected);
  }
  CHECK(naive_rate_sum < full_rate_sum - 0.03);

  // Tables: a moving ego (one pose per sample_data), 32-hex tokens, category index = raw id.
  const auto s0 = t.sample_data(t.keyframes(ds.id(0)).at("LIDAR_TOP"));
  const auto s1 = t.sample_data(t.keyframes(ds.id(1)).at("LIDAR_TOP"));
  const auto p0 = t.ego_pose(s0.ego_pose_token), p1 = t.ego_pose(s1.ego_pose_token);
  CHECK(std::hypot(p0.translation[0] - p1.translation[0], p0.translation[1] - p1.translation[1]) > 1.0);
  CHECK(p0.translation[2] == 0.0);
  CHECK(ds.id(0).size() == 32);
  CHECK(ds.id(0).find_first_not_of("0123456789abcdef") == std::string::npos);
  const auto cats = nlohmann::json::parse(limoe::io::read_file((root / "v1.0-mini" / "category.json").string()));
  REQUIRE(cats.size() == static_cast<size_t>(syn::kNumRawClasses));
  for (const auto& c : cats) CHECK(c.at("name").get<std::string>() == syn::raw_class_info(c.at("index").get<int>()).name);
  const auto scenes = nlohmann::json::parse(limoe::io::read_file((root / "v1.0-mini" / "scene.json").string()));
  REQUIRE(scenes.size() == 2);
  CHECK(scenes[0].at("nbr_samples") == 2);
  CHECK(scenes[1].at("nbr_samples") == 1);
}

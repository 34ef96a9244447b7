// Test scans and contexts for tests/limoe/corrupt.
#include "tests/limoe/corrupt/corrupt_test_support.h"

#include <ATen/ATen.h>

#include <cmath>
#include <cstring>

#include "limoe/corrupt/laser_calibration.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/data/ring_recovery.h"
#include "tests/support/fixtures.h"

namespace limoe::test {

std::shared_ptr<const data::LabelMap> kitti_label_map() {
  static const auto map = std::make_shared<const data::LabelMap>(data::LabelMap::load("semantickitti"));
  return map;
}

std::shared_ptr<const corrupt::LaserCalibration> hdl64_calibration() {
  static const auto cal = std::make_shared<const corrupt::LaserCalibration>(corrupt::read_laser_calibration(
      fixture("robo3d/create/semantickitti_c/snow/calib/20171102_64E_S3.yaml").string()));
  return cal;
}

corrupt::CorruptionContext kitti_context(bool with_calibration) {
  auto c = corrupt::CorruptionContext::semantickitti(kitti_label_map());
  if (with_calibration) c.laser_calibration = hdl64_calibration();
  return c;
}

data::Scan real_kitti_scan(int64_t stride, bool keep_ring) {
  static const data::Scan full = [] {
    const std::string dir = fixture("squeezesegv3/sample_data/sequences/00/velodyne").string();
    data::Scan s = data::read_kitti_scan(dir + "/000000.bin");
    s.labels = kitti_label_map()->map(data::read_semantic_kitti_labels(dir + "/000000.label", s.num_points()),
                                      dir + "/000000.label");
    s.ring = data::recover_rings(s.points, 64);
    s.source = dir + "/000000.bin";
    s.id = "00/000000";
    return s;
  }();
  data::Scan s = full;
  if (stride > 1) {
    const at::Tensor idx = at::arange(0, full.num_points(), stride, at::kLong);
    s.points = full.points.index_select(0, idx).contiguous();
    s.labels = full.labels.index_select(0, idx).contiguous();
    s.ring = full.ring.index_select(0, idx).contiguous();
  }
  if (!keep_ring) s.ring = at::Tensor();
  return s;
}

data::Scan ring_scan(int64_t per_ring, int64_t cars) {
  const auto& lm = *kitti_label_map();
  const int64_t road = lm.class_index("road"), building = lm.class_index("building"), car = lm.class_index("car");
  const int64_t n = 64 * per_ring;
  data::Scan s;
  s.points = at::empty({n, 4}, at::kFloat);
  s.labels = at::empty({n}, at::kLong);
  s.ring = at::empty({n}, at::kLong);
  float* p = s.points.data_ptr<float>();
  int64_t* l = s.labels.data_ptr<int64_t>();
  int64_t* r = s.ring.data_ptr<int64_t>();
  int64_t cars_left = cars;
  for (int64_t ring = 0; ring < 64; ++ring) {
    const double elev = (2.0 - ring * 26.0 / 63.0) * M_PI / 180.0;
    for (int64_t k = 0; k < per_ring; ++k) {
      const int64_t i = ring * per_ring + k;
      // Sensor order: azimuth decreasing from +π like KITTI's scan pattern.
      const double az = M_PI - (k + 0.5) * 2.0 * M_PI / per_ring;
      double range = 20.0 / std::cos(elev);
      int64_t label = building;
      if (elev < 0 && 1.73 / std::tan(-elev) < 20.0) {
        range = 1.73 / std::sin(-elev);
        label = road;
      }
      if (cars_left > 0 && std::fabs(az) < 0.5 && label == building) {
        range = 8.0 / std::cos(elev);
        label = car;
        --cars_left;
      }
      const double h = range * std::cos(elev);
      p[i * 4 + 0] = static_cast<float>(h * std::cos(az));
      p[i * 4 + 1] = static_cast<float>(h * std::sin(az));
      p[i * 4 + 2] = static_cast<float>(range * std::sin(elev));
      p[i * 4 + 3] = static_cast<float>(0.2 + 0.3 * ((k * 7 + ring * 13) % 10) / 10.0);
      l[i] = label;
      r[i] = ring;
    }
  }
  s.source = "ring_scan";
  return s;
}

std::map<int64_t, int64_t> label_counts(const data::Scan& scan) {
  std::map<int64_t, int64_t> h;
  const at::Tensor l = scan.labels.contiguous();
  const int64_t* p = l.data_ptr<int64_t>();
  for (int64_t i = 0; i < l.numel(); ++i) ++h[p[i]];
  return h;
}

std::vector<float> point_row(const data::Scan& scan, int64_t i) {
  const at::Tensor row = scan.points[i].contiguous();
  const float* p = row.data_ptr<float>();
  return std::vector<float>(p, p + 4);
}

bool same_bits(const at::Tensor& a, const at::Tensor& b) {
  if (a.defined() != b.defined()) return false;
  if (!a.defined()) return true;
  if (a.sizes() != b.sizes() || a.scalar_type() != b.scalar_type()) return false;
  const at::Tensor x = a.contiguous(), y = b.contiguous();
  return std::memcmp(x.data_ptr(), y.data_ptr(), x.numel() * x.element_size()) == 0;
}

}  // namespace limoe::test

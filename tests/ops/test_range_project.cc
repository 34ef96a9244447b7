// limoe::range_project against the formula of docs/upstream.md §1.5 written out per point, hand-made
// points with known pixels, and the real SemanticKITTI scan (all 64 rings land on 64 rows).
#include <ATen/ATen.h>

#include <cmath>
#include <fstream>

#include "ops/range_project.h"
#include "tests/ops/op_test_utils.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

constexpr double kPi = 3.14159265358979323846;

// docs/upstream.md §1.5 in its own words: yaw = -atan2(y, x), u = 0.5 (yaw / pi + 1) W.
void reference_pixel(double x, double y, double z, int64_t H, int64_t W, double up, double down,
                     int64_t& row, int64_t& col, double& depth) {
  depth = std::sqrt(x * x + y * y + z * z);
  const double yaw = -std::atan2(y, x);
  const double pitch = depth > 0 ? std::asin(z / depth) : 0.0;
  const double fov = (std::abs(up) + std::abs(down)) / 180.0 * kPi;
  const double u = 0.5 * (yaw / kPi + 1.0) * W;
  const double v = (1.0 - (pitch + std::abs(down) / 180.0 * kPi) / fov) * H;
  col = std::min<int64_t>(W - 1, std::max<int64_t>(0, static_cast<int64_t>(std::floor(u))));
  const double fv = std::floor(v);
  row = fv < 0 ? 0 : fv > H - 1 ? H - 1 : static_cast<int64_t>(fv);
}

}  // namespace

TEST_CASE("range_project equals the formula per point", "[ops][range_project]") {
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (int64_t n : {0, 1, 5, 2000}) {
      DYNAMIC_SECTION("dtype " << dtype << " N " << n) {
        at::Tensor pts = (at::randn({n, 3}, at::kDouble) * 15).to(dtype);
        auto [rows, cols, depth] = limoe::ops::range_project(pts, 32, 480, 10.0, -30.0);
        REQUIRE(rows.scalar_type() == at::kLong);
        REQUIRE(cols.scalar_type() == at::kLong);
        REQUIRE(depth.scalar_type() == dtype);
        REQUIRE(rows.size(0) == n);
        const at::Tensor p = pts.to(at::kDouble);
        auto pa = p.accessor<double, 2>();
        for (int64_t i = 0; i < n; ++i) {
          int64_t r, c;
          double d;
          reference_pixel(pa[i][0], pa[i][1], pa[i][2], 32, 480, 10.0, -30.0, r, c, d);
          REQUIRE(rows[i].item<int64_t>() == r);
          REQUIRE(cols[i].item<int64_t>() == c);
          REQUIRE(depth[i].item<double>() == Approx(d).epsilon(1e-6));
        }
      }
    }
  }
}

TEST_CASE("range_project hand-computed pixels", "[ops][range_project]") {
  // KITTI: 64 x 512, +3 / -25 degrees. Pitch 0 gives v = (1 - 25/28) * 64 = 6.857 -> row 6.
  at::Tensor pts = at::tensor({1.0, 0.0, 0.0,     // ahead: u = W/2
                               0.0, 1.0, 0.0,     // left: atan2 = pi/2, u = W/4
                               -1.0, 0.0, 0.0,    // behind, +0 side: atan2 = pi, u = 0
                               -1.0, -0.0, 0.0,   // behind, -0 side: atan2 = -pi, u = W -> W-1
                               0.0, 0.0, 0.0,     // origin: pitch 0, col W/2
                               1.0, 0.0, 10.0,    // far above the FoV -> row 0
                               1.0, 0.0, -10.0},  // far below -> row H-1
                              at::kDouble)
                       .view({-1, 3});
  auto [rows, cols, depth] = limoe::ops::range_project(pts, 64, 512, 3.0, -25.0);
  const std::vector<int64_t> want_cols = {256, 128, 0, 511, 256, 256, 256};
  const std::vector<int64_t> want_rows = {6, 6, 6, 6, 6, 0, 63};
  for (size_t i = 0; i < want_cols.size(); ++i) {
    CHECK(cols[i].item<int64_t>() == want_cols[i]);
    CHECK(rows[i].item<int64_t>() == want_rows[i]);
  }
  CHECK(depth[5].item<double>() == Approx(std::sqrt(101.0)));
  CHECK(depth[4].item<double>() == 0.0);
}

TEST_CASE("range_project puts the 64 KITTI rings on 64 rows", "[ops][range_project][fixture]") {
  const auto path = limoe::test::fixture("squeezesegv3/sample_data/sequences/00/velodyne/000000.bin");
  std::ifstream in(path, std::ios::binary);
  std::vector<float> raw(124668 * 4);
  in.read(reinterpret_cast<char*>(raw.data()), raw.size() * sizeof(float));
  at::Tensor xyz = at::from_blob(raw.data(), {124668, 4}, at::kFloat).slice(1, 0, 3).contiguous();
  // docs/fixtures.md §1.1: with 64 x 1024 and +3 / -25 degrees all 64 rows are used.
  auto [rows, cols, depth] = limoe::ops::range_project(xyz, 64, 1024, 3.0, -25.0);
  CHECK(std::get<0>(at::_unique(rows)).numel() == 64);
  CHECK(rows.min().item<int64_t>() == 0);
  CHECK(rows.max().item<int64_t>() == 63);
  CHECK(cols.max().item<int64_t>() <= 1023);
  // First point of the scan (52.898, 0.0230, 1.998): straight ahead, slightly up.
  CHECK(cols[0].item<int64_t>() == 511);
  CHECK(depth[0].item<float>() == Approx(std::sqrt(52.898 * 52.898 + 0.023 * 0.023 + 1.998 * 1.998)).epsilon(1e-4));
}

TEST_CASE("range_project rejects bad input, naming the argument", "[ops][range_project][errors]") {
  using limoe::ops::range_project;
  LIMOE_REQUIRE_THROWS_WITH_ALL(range_project(at::rand({3, 2}), 8, 8, 3, -25), "points_xyz",
                                "[3, 2]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(range_project(at::rand({3, 3}), 0, 8, 3, -25), "H and W");
  LIMOE_REQUIRE_THROWS_WITH_ALL(range_project(at::rand({3, 3}), 8, 8, 0, 0), "fov");
  at::Tensor p = at::rand({3, 3});
  p[1][0] = INFINITY;
  LIMOE_REQUIRE_THROWS_WITH_ALL(range_project(p, 8, 8, 3, -25), "points_xyz row 1",
                                "not finite");
}

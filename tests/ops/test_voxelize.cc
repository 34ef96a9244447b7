// limoe::voxelize against sort-unique of floor(p / s) in a slow loop, on random and real scans.
#include <ATen/ATen.h>

#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include "ops/voxelize.h"
#include "tests/ops/op_test_utils.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using Key = std::array<int64_t, 4>;

// Reference: floor in double per point, std::set for sort-unique, std::map for the inverse.
void check_against_reference(const at::Tensor& pts, const at::Tensor& batch,
                             std::array<double, 3> size) {
  auto [coords, inverse] = limoe::ops::voxelize(pts, batch, size);
  const at::Tensor p64 = pts.to(at::kDouble).contiguous();
  const at::Tensor b64 = batch.contiguous();
  auto p = p64.accessor<double, 2>();
  auto b = b64.accessor<int64_t, 1>();
  const int64_t n = p64.size(0);
  std::vector<Key> keys(n);
  std::set<Key> unique;
  for (int64_t i = 0; i < n; ++i) {
    keys[i] = {b[i], static_cast<int64_t>(std::floor(p[i][0] / size[0])),
               static_cast<int64_t>(std::floor(p[i][1] / size[1])),
               static_cast<int64_t>(std::floor(p[i][2] / size[2]))};
    unique.insert(keys[i]);
  }
  REQUIRE(coords.scalar_type() == at::kInt);
  REQUIRE(inverse.scalar_type() == at::kLong);
  REQUIRE(coords.size(0) == static_cast<int64_t>(unique.size()));
  REQUIRE(coords.size(1) == 4);
  REQUIRE(inverse.size(0) == n);
  std::map<Key, int64_t> row;
  const int32_t* c = coords.data_ptr<int32_t>();
  int64_t r = 0;
  for (const Key& k : unique) {
    for (int f = 0; f < 4; ++f) REQUIRE(c[4 * r + f] == k[f]);
    row[k] = r++;
  }
  const int64_t* inv = inverse.data_ptr<int64_t>();
  for (int64_t i = 0; i < n; ++i) REQUIRE(inv[i] == row[keys[i]]);
}

}  // namespace

TEST_CASE("voxelize equals sort-unique of floor(p / s)", "[ops][voxelize]") {
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (int64_t n : {0, 1, 7, 300, 5000}) {
      DYNAMIC_SECTION("dtype " << dtype << " N " << n) {
        // Spread over negative and positive coordinates, three scans, many shared voxels.
        at::Tensor pts = (at::rand({n, 3}, at::kDouble) * 6 - 3).to(dtype);
        at::Tensor batch = at::randint(0, 3, {n}, at::kLong);
        check_against_reference(pts, batch, {0.5, 0.25, 1.0});
      }
    }
  }
}

TEST_CASE("voxelize on the real SemanticKITTI scan, cubic 0.05 m", "[ops][voxelize][fixture]") {
  const auto path = limoe::test::fixture("squeezesegv3/sample_data/sequences/00/velodyne/000000.bin");
  std::ifstream in(path, std::ios::binary);
  std::vector<float> raw(124668 * 4);
  in.read(reinterpret_cast<char*>(raw.data()), raw.size() * sizeof(float));
  REQUIRE(in.gcount() == static_cast<std::streamsize>(raw.size() * sizeof(float)));
  at::Tensor xyz = at::from_blob(raw.data(), {124668, 4}, at::kFloat).slice(1, 0, 3).contiguous();
  at::Tensor batch = at::zeros({124668}, at::kLong);
  check_against_reference(xyz, batch, {0.05, 0.05, 0.05});
}

TEST_CASE("voxelize rejects bad input, naming the argument", "[ops][voxelize][errors]") {
  using limoe::ops::voxelize;
  at::Tensor pts = at::rand({4, 3});
  at::Tensor batch = at::zeros({4}, at::kLong);
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(at::rand({4, 4}), batch, {1, 1, 1}), "points_xyz",
                                "[4, 4]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(at::ones({4, 3}, at::kInt), batch, {1, 1, 1}),
                                "points_xyz", "float32 or float64");
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(pts, at::zeros({4}, at::kInt), {1, 1, 1}), "batch");
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(pts, at::zeros({5}, at::kLong), {1, 1, 1}), "batch",
                                "[5]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(pts, batch, {1, 0, 1}), "voxel_size[1]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(pts, batch, {1, -2, 1}), "voxel_size[1]");
  at::Tensor nan_pts = pts.clone();
  nan_pts[2][1] = NAN;
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(nan_pts, batch, {1, 1, 1}), "points_xyz", "row 2",
                                "not finite");
  at::Tensor far = pts.clone();
  far[3][2] = 1e7;
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(far, batch, {0.05, 0.05, 0.05}), "row 3",
                                "voxel z", "outside [-65536, 65535]");
  at::Tensor bad_batch = batch.clone();
  bad_batch[1] = -1;
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(pts, bad_batch, {1, 1, 1}), "row 1", "batch = -1");
  bad_batch[1] = 5000;
  LIMOE_REQUIRE_THROWS_WITH_ALL(voxelize(pts, bad_batch, {1, 1, 1}), "batch = 5000",
                                "[0, 4095]");
}

TEST_CASE("voxelize is bit-identical for 1 and 2 threads", "[ops][voxelize][determinism]") {
  at::Tensor pts = at::randn({200000, 3}) * 20;
  at::Tensor batch = at::randint(0, 4, {200000}, at::kLong);
  auto run = [&] { return limoe::ops::voxelize(pts, batch, {0.1, 0.1, 0.1}); };
  auto [c1, i1] = limoe::test::with_threads(1, run);
  auto [c2, i2] = limoe::test::with_threads(2, run);
  CHECK(limoe::test::bit_identical(c1, c2));
  CHECK(limoe::test::bit_identical(i1, i2));
}

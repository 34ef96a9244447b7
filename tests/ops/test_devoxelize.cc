// limoe::devoxelize against a naive loop (linear search over voxels for each corner), hand-made
// cases, central-difference gradients and thread-count determinism.
#include <ATen/ATen.h>

#include <cmath>

#include "ops/devoxelize.h"
#include "ops/voxelize.h"
#include "tests/ops/op_test_utils.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

at::Tensor reference_devoxelize(const at::Tensor& feats, const at::Tensor& coords,
                                const at::Tensor& points, const at::Tensor& batch) {
  const at::Tensor f = feats.to(at::kDouble);
  const at::Tensor p = points.to(at::kDouble);
  auto ca = coords.accessor<int32_t, 2>();
  auto pa = p.accessor<double, 2>();
  auto ba = batch.accessor<int64_t, 1>();
  const int64_t n = p.size(0), m = coords.size(0);
  at::Tensor out = at::zeros({n, f.size(1)}, at::kDouble);
  for (int64_t i = 0; i < n; ++i) {
    double total = 0;
    at::Tensor acc = at::zeros({f.size(1)}, at::kDouble);
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz) {
          const double cx = std::floor(pa[i][0]) + dx, cy = std::floor(pa[i][1]) + dy,
                       cz = std::floor(pa[i][2]) + dz;
          const double w = (1 - std::abs(pa[i][0] - cx)) * (1 - std::abs(pa[i][1] - cy)) *
                           (1 - std::abs(pa[i][2] - cz));
          for (int64_t v = 0; v < m; ++v)
            if (ca[v][0] == ba[i] && ca[v][1] == cx && ca[v][2] == cy && ca[v][3] == cz && w > 0) {
              acc += w * f[v];
              total += w;
            }
        }
    if (total > 0) out[i] = acc / total;
  }
  return out;
}

}  // namespace

TEST_CASE("devoxelize equals a naive trilinear loop", "[ops][devoxelize]") {
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (int64_t n : {0, 1, 30}) {
      DYNAMIC_SECTION("dtype " << dtype << " N " << n) {
        // Voxels of two scans on a small grid with holes; negative coordinates included.
        at::Tensor grid = at::randint(-3, 3, {60, 3}).to(at::kFloat);
        at::Tensor gb = at::randint(0, 2, {60}, at::kLong);
        auto [coords, inv] = limoe::ops::voxelize(grid, gb, {1, 1, 1});
        at::Tensor feats = at::randn({coords.size(0), 3}, at::kDouble).to(dtype);
        at::Tensor points = (at::rand({n, 3}, at::kDouble) * 7 - 3.5).to(dtype);
        at::Tensor batch = at::randint(0, 2, {n}, at::kLong);
        at::Tensor out = limoe::ops::devoxelize(feats, coords, points, batch);
        at::Tensor want = reference_devoxelize(feats, coords, points, batch);
        REQUIRE(out.sizes() == want.sizes());
        REQUIRE(out.scalar_type() == dtype);
        const double tol = dtype == at::kFloat ? 1e-5 : 1e-12;
        CHECK(at::allclose(out.to(at::kDouble), want, tol, tol));
      }
    }
  }
}

TEST_CASE("devoxelize hand-computed cases", "[ops][devoxelize]") {
  at::Tensor coords = at::tensor({0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0}, at::kInt).view({3, 4});
  at::Tensor feats = at::tensor({1.0, 3.0, 10.0}, at::kDouble).view({3, 1});
  at::Tensor points = at::tensor({0.0, 0.0, 0.0,     // on voxel (0,0,0): exactly its feature
                                  0.25, 0.0, 0.0,    // 3/4 of voxel 0 + 1/4 of voxel 1
                                  0.5, 0.5, 0.5,     // only voxels 0 and 1 present, equal weight
                                  5.0, 5.0, 5.0,     // no neighbour: 0
                                  0.0, 0.0, 0.0},    // batch 1: voxel (1,0,0,0) only
                                 at::kDouble)
                         .view({5, 3});
  at::Tensor batch = at::tensor({0, 0, 0, 0, 1}, at::kLong);
  at::Tensor out = limoe::ops::devoxelize(feats, coords, points, batch);
  CHECK(out[0][0].item<double>() == Approx(1.0));
  CHECK(out[1][0].item<double>() == Approx(0.75 * 1 + 0.25 * 3));
  CHECK(out[2][0].item<double>() == Approx(2.0));
  CHECK(out[3][0].item<double>() == 0.0);
  CHECK(out[4][0].item<double>() == Approx(10.0));
}

TEST_CASE("devoxelize gradient equals central differences", "[ops][devoxelize][grad]") {
  at::Tensor grid = at::randint(-2, 3, {40, 3}).to(at::kFloat);
  auto [coords, inv] = limoe::ops::voxelize(grid, at::zeros({40}, at::kLong), {1, 1, 1});
  at::Tensor feats = at::randn({coords.size(0), 2}, at::kDouble);
  at::Tensor points = at::rand({25, 3}, at::kDouble) * 5 - 2.5;
  at::Tensor batch = at::zeros({25}, at::kLong);
  auto f = [&](const std::vector<at::Tensor>& in) {
    return limoe::ops::devoxelize(in[0], coords, points, batch);
  };
  CHECK(limoe::test::gradient_error(f, {feats}, 0) < 1e-7);
}

TEST_CASE("devoxelize rejects bad input, naming the argument", "[ops][devoxelize][errors]") {
  using limoe::ops::devoxelize;
  at::Tensor coords = at::tensor({0, 0, 0, 0, 0, 1, 0, 0}, at::kInt).view({2, 4});
  at::Tensor feats = at::randn({2, 3});
  at::Tensor pts = at::rand({4, 3});
  at::Tensor batch = at::zeros({4}, at::kLong);
  LIMOE_REQUIRE_THROWS_WITH_ALL(devoxelize(at::randn({3, 3}), coords, pts, batch),
                                "voxel_feats has 3 rows", "voxel_coords has 2");
  LIMOE_REQUIRE_THROWS_WITH_ALL(devoxelize(feats, coords.to(at::kLong), pts, batch),
                                "voxel_coords", "Int");
  at::Tensor dup = at::tensor({0, 1, 2, 3, 0, 1, 2, 3}, at::kInt).view({2, 4});
  LIMOE_REQUIRE_THROWS_WITH_ALL(devoxelize(feats, dup, pts, batch), "voxel_coords",
                                "(0, 1, 2, 3)", "twice", "rows 0 and 1");
  LIMOE_REQUIRE_THROWS_WITH_ALL(devoxelize(feats, coords, at::rand({4, 2}), batch), "points");
  LIMOE_REQUIRE_THROWS_WITH_ALL(devoxelize(feats, coords, pts, at::zeros({3}, at::kLong)),
                                "batch");
  at::Tensor nan_pts = pts.clone();
  nan_pts[3][0] = NAN;
  LIMOE_REQUIRE_THROWS_WITH_ALL(devoxelize(feats, coords, nan_pts, batch), "points row 3",
                                "not finite");
  at::Tensor big = coords.clone();
  big[1][2] = 70000;
  LIMOE_REQUIRE_THROWS_WITH_ALL(devoxelize(feats, big, pts, batch), "voxel_coords row 1",
                                "y = 70000");
}

TEST_CASE("devoxelize is bit-identical for 1 and 2 threads", "[ops][devoxelize][determinism]") {
  at::Tensor grid = at::randn({60000, 3}) * 30;
  auto [coords, inv] = limoe::ops::voxelize(grid, at::zeros({60000}, at::kLong), {1, 1, 1});
  at::Tensor feats = at::randn({coords.size(0), 16});
  at::Tensor points = grid + at::rand({60000, 3}) - 0.5;
  at::Tensor batch = at::zeros({60000}, at::kLong);
  at::Tensor grad = at::randn({60000, 16});
  auto run = [&] {
    at::Tensor f = feats.clone().requires_grad_(true);
    at::Tensor out = limoe::ops::devoxelize(f, coords, points, batch);
    out.backward(grad);
    return std::make_pair(out.detach(), f.grad());
  };
  limoe::test::check_pair_same_at_1_and_2_threads(run);
}

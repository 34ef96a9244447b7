// SLIC superpixels: segment count near the target, ids consecutive, edges of flat regions respected.
#include <ATen/ATen.h>

#include "limoe/geometry/superpixels.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

TEST_CASE("SLIC gives about the target count of consecutive segments that follow colour edges", "[geometry][slic]") {
  // Left half red, right half blue, 224x448 (the stage-1 image size).
  const int64_t H = 224, W = 448;
  at::Tensor img = at::zeros({H, W, 3}, at::kByte);
  img.slice(1, 0, W / 2).select(2, 0).fill_(220);
  img.slice(1, W / 2, W).select(2, 2).fill_(220);
  img.add_(at::randint(0, 20, {H, W, 3}, at::kByte));  // texture, so SLIC has something to cluster
  at::Tensor seg = limoe::geometry::slic_superpixels(img);
  REQUIRE(seg.sizes() == at::IntArrayRef({H, W}));
  const int64_t n = seg.max().item<int64_t>() + 1;
  CHECK(n >= 75);
  CHECK(n <= 300);
  // consecutive ids: every id in [0, n) is used
  CHECK(at::bincount(seg.flatten()).gt(0).all().item<bool>());
  CHECK(seg[0][0].item<int64_t>() == 0);  // raster-order numbering
  // segments follow the colour edge: pixels whose segment lies mostly on the other side are rare
  at::Tensor side = at::zeros({H, W}, at::kLong);
  side.slice(1, W / 2, W).fill_(1);
  at::Tensor right_share = at::zeros({n}, at::kDouble).index_add_(0, seg.flatten(), side.flatten().to(at::kDouble)) /
                           at::bincount(seg.flatten()).to(at::kDouble);
  at::Tensor majority = right_share.gt(0.5).to(at::kLong).index_select(0, seg.flatten());
  const double wrong = majority.ne(side.flatten()).to(at::kDouble).mean().item<double>();
  CHECK(wrong < 0.01);
  // deterministic
  CHECK(at::equal(seg, limoe::geometry::slic_superpixels(img)));
}

TEST_CASE("SLIC rejects images of the wrong shape or type", "[geometry][slic][errors]") {
  CHECK_THROWS_WITH(limoe::geometry::slic_superpixels(at::zeros({10, 10}, at::kByte)), Catch::Contains("[H, W, 3] uint8"));
  CHECK_THROWS_WITH(limoe::geometry::slic_superpixels(at::zeros({10, 10, 3}, at::kFloat)), Catch::Contains("uint8"));
}

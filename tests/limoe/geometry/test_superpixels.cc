// SLIC superpixels: segment count near the target, ids consecutive, edges of flat regions respected;
// the full-resolution path against scikit-image's segment sizes on the real nuScenes images.
#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "limoe/data/image_io.h"
#include "limoe/geometry/slic_full_resolution.h"
#include "limoe/geometry/superpixels.h"
#include "tests/support/fixtures.h"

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

namespace {

// The share-q quantile (nearest rank) of ascending sizes.
double size_quantile(const std::vector<int64_t>& sorted, double q) {
  return static_cast<double>(sorted[static_cast<size_t>(std::lround(q * static_cast<double>(sorted.size() - 1)))]);
}

std::vector<int64_t> sorted_sizes(const at::Tensor& ids) {
  const at::Tensor counts = at::bincount(ids.flatten());
  std::vector<int64_t> v(counts.data_ptr<int64_t>(), counts.data_ptr<int64_t>() + counts.numel());
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace

TEST_CASE("full-resolution SLIC matches scikit-image's segment count and sizes on the nuScenes images",
          "[geometry][slic][real]") {
  // Reference: tests/limoe/geometry/reference/skimage_slic150_nuscenes_demo.txt, written by
  // skimage 0.19.3 (the generating command is in skimage_slic_sizes.py beside it).
  const std::filesystem::path folder = limoe::test::fixture("mmdet3d/demo/data/nuscenes");
  std::ifstream ref(limoe::test::source_path("tests/limoe/geometry/reference/skimage_slic150_nuscenes_demo.txt"));
  REQUIRE(ref.good());
  std::string line;
  int cameras = 0;
  while (std::getline(ref, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream in(line);
    std::string camera;
    int64_t count = 0;
    in >> camera >> count;
    std::vector<int64_t> want(static_cast<size_t>(count));
    for (auto& v : want) in >> v;
    std::filesystem::path image;
    for (const auto& e : std::filesystem::directory_iterator(folder))
      if (e.path().filename().string().find("__" + camera + "__") != std::string::npos) image = e.path();
    INFO(camera << " " << image.string());
    REQUIRE(!image.empty());
    const at::Tensor ids = limoe::geometry::slic_full_resolution(limoe::data::read_image_rgb(image.string()));
    REQUIRE(ids.sizes() == at::IntArrayRef({900, 1600}));
    const std::vector<int64_t> got = sorted_sizes(ids);
    CHECK(std::abs(static_cast<int64_t>(got.size()) - count) <= 2);
    for (double q : {0.0, 0.1, 0.5, 0.9}) {
      INFO("size quantile " << q << ": ours " << size_quantile(got, q) << ", skimage " << size_quantile(want, q));
      CHECK(size_quantile(got, q) == Approx(size_quantile(want, q)).epsilon(0.05));
    }
    // ids 0..S-1 in raster order of their first pixel
    CHECK(ids[0][0].item<int64_t>() == 0);
    CHECK(at::bincount(ids.flatten()).gt(0).all().item<bool>());
    ++cameras;
  }
  CHECK(cameras == 6);
}

TEST_CASE("resize_segments_nearest: floor(dst * in / out) sampling, renumbered in raster order", "[geometry][slic]") {
  // 2x4 ids resized to 1x2: samples (0, 0) and (0, 2) -> ids 7 and 3 -> 0 and 1.
  const at::Tensor ids = at::tensor({7, 7, 3, 3, 5, 5, 9, 9}, at::kLong).view({2, 4});
  CHECK(at::equal(limoe::geometry::resize_segments_nearest(ids, 1, 2), at::tensor({0, 1}, at::kLong).view({1, 2})));
  // Upsampling 2x4 -> 4x8 repeats each pixel; ids renumbered 7->0, 3->1, 5->2, 9->3.
  const at::Tensor up = limoe::geometry::resize_segments_nearest(ids, 4, 8);
  CHECK(up[0][0].item<int64_t>() == 0);
  CHECK(up[0][7].item<int64_t>() == 1);
  CHECK(up[3][0].item<int64_t>() == 2);
  CHECK(up[3][7].item<int64_t>() == 3);
  CHECK_THROWS_WITH(limoe::geometry::resize_segments_nearest(ids.to(at::kInt), 1, 2), Catch::Contains("int64"));
}

TEST_CASE("full-resolution SLIC: flat halves, determinism, bad input", "[geometry][slic]") {
  // 60x120 with a textured red left and blue right half: the grid of 150 seeds on 7200 pixels has
  // steps of 7 (sqrt(48) = 6.93), 9 x 17 = 153 seeds; segments follow the colour edge.
  at::Tensor img = at::zeros({60, 120, 3}, at::kByte);
  img.slice(1, 0, 60).select(2, 0).fill_(220);
  img.slice(1, 60, 120).select(2, 2).fill_(220);
  img.add_(at::randint(0, 20, {60, 120, 3}, at::kByte));
  const at::Tensor ids = limoe::geometry::slic_full_resolution(img);
  const int64_t n = ids.max().item<int64_t>() + 1;
  CHECK(n >= 40);
  CHECK(n <= 160);
  // Pixels whose segment lies mostly on the other side of the colour edge are rare.
  at::Tensor side = at::zeros({60, 120}, at::kLong);
  side.slice(1, 60, 120).fill_(1);
  const at::Tensor flat = ids.flatten();
  const at::Tensor right_share = at::zeros({n}, at::kDouble).index_add_(0, flat, side.flatten().to(at::kDouble)) /
                                 at::bincount(flat).to(at::kDouble);
  const at::Tensor majority = right_share.gt(0.5).to(at::kLong).index_select(0, flat);
  CHECK(majority.ne(side.flatten()).to(at::kDouble).mean().item<double>() < 0.02);
  CHECK(at::equal(ids, limoe::geometry::slic_full_resolution(img)));
  CHECK_THROWS_WITH(limoe::geometry::slic_full_resolution(at::zeros({4, 4}, at::kByte)), Catch::Contains("[H, W, 3] uint8"));
}

// Stage-1 camera views: pairs land on the right resized pixels; flipping keeps them consistent.
#include <ATen/ATen.h>

#include "limoe/data/image_io.h"
#include "limoe/geometry/image_pairing.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
limoe::data::Scan scan_with_camera() {
  limoe::data::Scan s;
  s.source = "test-scan";
  // Points straight ahead at depth 10 (x fwd): centre, 2 m left, 1 m up; and one behind.
  s.points = at::tensor({10.0f, 0.0f, 0.0f, 0.0f, 10.0f, 2.0f, 0.0f, 0.0f, 10.0f, 0.0f, 1.0f, 0.0f, -4.0f, 0.0f, 0.0f, 0.0f})
                 .reshape({4, 4});
  limoe::data::Camera c;
  c.name = "front";
  c.width = 800;
  c.height = 400;
  c.intrinsics = {400, 0, 400, 0, 400, 200, 0, 0, 1};
  c.lidar_to_cam = {0, -1, 0, 0, 0, 0, -1, 0, 1, 0, 0, 0, 0, 0, 0, 1};
  // Left half of the image is class 1, right half class 2; colours alike.
  c.image = at::zeros({400, 800, 3}, at::kByte);
  c.image.slice(1, 0, 400).select(2, 0).fill_(200);
  c.image.slice(1, 400, 800).select(2, 2).fill_(200);
  c.class_mask = at::ones({400, 800}, at::kLong);
  c.class_mask.slice(1, 400, 800).fill_(2);
  s.cameras.push_back(c);
  return s;
}
}  // namespace

TEST_CASE("camera views rescale pairs to the network size", "[geometry][pairing]") {
  auto scan = scan_with_camera();
  limoe::geometry::PairingOptions o;  // 224 x 448
  auto view = limoe::geometry::make_camera_view(scan, scan.cameras[0], o);
  REQUIRE(view.image.sizes() == at::IntArrayRef({3, 224, 448}));
  REQUIRE(view.superpixels.sizes() == at::IntArrayRef({224, 448}));
  CHECK(view.num_superpixels > 10);
  REQUIRE(at::equal(view.point_index, at::tensor({0, 1, 2}, at::kLong)));
  // Upstream's rule (LiMoE / SLidR): round(round(u) * 448 / 800), clamped. centre (400, 200) ->
  // (224, 112); 2 m left at 10 m: u = 400 - 80 = 320 -> 179.2 -> 179
  CHECK(view.cols[0].item<int64_t>() == 224);
  CHECK(view.rows[0].item<int64_t>() == 112);
  CHECK(view.cols[1].item<int64_t>() == 179);
  CHECK(view.rows[2].item<int64_t>() == 90);   // 1 m up at 10 m: v = 160 -> 160 * 224 / 400 = 89.6 -> 90
  // the class under each pair: point 1 (u = 320 < 400) is on the left half
  CHECK(view.class_mask[view.rows[1]][view.cols[1]].item<int64_t>() == 1);
  // normalised image: red channel on the left = (200/255 - 0.485) / 0.229
  CHECK(view.image[0][10][10].item<float>() == Approx((200.0f / 255.0f - 0.485f) / 0.229f).epsilon(1e-4));
}

TEST_CASE("camera pairs: upstream margins (0 < u < W - 1) and rounding against the floor rule", "[geometry][pairing]") {
  auto scan = scan_with_camera();
  // Point 4 at depth 10, y = 9.984375 (float-exact): u = 400 - 399.375 = 0.625, inside upstream's
  // u > 0, outside the devkit's u > 1. Point 5: u = 400 + 399.375 = 799.375 > W - 1 = 799, out in both.
  scan.points = at::cat({scan.points, at::tensor({10.0f, 9.984375f, 0.0f, 0.0f, 10.0f, -9.984375f, 0.0f, 0.0f}).reshape({2, 4})});
  limoe::geometry::PairingOptions o;
  o.compute_superpixels = false;
  const auto up = limoe::geometry::make_camera_view(scan, scan.cameras[0], o);
  REQUIRE(at::equal(up.point_index, at::tensor({0, 1, 2, 4}, at::kLong)));
  CHECK(up.cols[3].item<int64_t>() == 1);  // round(0.625) = 1 -> 1 * 0.56 = 0.56 -> 1
  CHECK(up.rows[3].item<int64_t>() == 112);
  o.upstream_pixels = false;
  const auto fl = limoe::geometry::make_camera_view(scan, scan.cameras[0], o);
  REQUIRE(at::equal(fl.point_index, at::tensor({0, 1, 2}, at::kLong)));
  CHECK(fl.rows[2].item<int64_t>() == 89);  // floor(89.6)
  CHECK(fl.cols[1].item<int64_t>() == 179);
}

TEST_CASE("flipping a camera view mirrors image, segments, mask and pairs together", "[geometry][pairing]") {
  auto scan = scan_with_camera();
  auto view = limoe::geometry::make_camera_view(scan, scan.cameras[0], {});
  auto flipped = limoe::geometry::flip_horizontal(view);
  for (int64_t i = 0; i < view.point_index.size(0); ++i) {
    const int64_t r = view.rows[i].item<int64_t>(), c = view.cols[i].item<int64_t>();
    const int64_t fc = flipped.cols[i].item<int64_t>();
    CHECK(fc == 447 - c);
    CHECK(flipped.superpixels[r][fc].item<int64_t>() == view.superpixels[r][c].item<int64_t>());
    CHECK(flipped.class_mask[r][fc].item<int64_t>() == view.class_mask[r][c].item<int64_t>());
    CHECK(flipped.image[1][r][fc].item<float>() == view.image[1][r][c].item<float>());
  }
}

TEST_CASE("camera views need an image", "[geometry][pairing][errors]") {
  auto scan = scan_with_camera();
  scan.cameras[0].image = at::Tensor();
  CHECK_THROWS_WITH(limoe::geometry::make_camera_view(scan, scan.cameras[0], {}),
                    Catch::Contains("test-scan") && Catch::Contains("no image"));
}

TEST_CASE("precomputed upstream superpixels: <dir>/<camera token>.png, resized nearest", "[geometry][pairing]") {
  auto scan = scan_with_camera();
  const auto dir = limoe::test::scratch_dir("precomputed_superpixels");
  // 800x400 ids: 200-pixel squares numbered 10 + x / 200 + 4 * (y / 200) (upstream's ids need not
  // start at 0).
  const at::Tensor xs = at::arange(800, at::kLong).div(200, "floor").view({1, 800});
  const at::Tensor ys = at::arange(400, at::kLong).div(200, "floor").view({400, 1});
  limoe::data::write_mask_png((dir / "tok_front.png").string(), 10 + xs + 4 * ys);
  scan.cameras[0].token = "tok_front";
  limoe::geometry::PairingOptions o;
  o.superpixels.precomputed_dir = dir.string();
  const auto view = limoe::geometry::make_camera_view(scan, scan.cameras[0], o);
  // Nearest: src = floor(dst * 800 / 448) and floor(dst * 400 / 224); the first row meets squares
  // 10..13 (ids 0..3), rows from 112 on squares 14..17 (4..7).
  REQUIRE(view.superpixels.sizes() == at::IntArrayRef({224, 448}));
  CHECK(view.num_superpixels == 8);
  CHECK(view.superpixels[0][0].item<int64_t>() == 0);
  CHECK(view.superpixels[0][447].item<int64_t>() == 3);
  CHECK(view.superpixels[223][0].item<int64_t>() == 4);
  CHECK(view.superpixels[111][111].item<int64_t>() == 0);  // src (198, 198): square 10
  CHECK(view.superpixels[112][112].item<int64_t>() == 5);  // src (200, 200): square 15
  // Errors name the problem and the file.
  scan.cameras[0].token = "missing";
  CHECK_THROWS_WITH(limoe::geometry::make_camera_view(scan, scan.cameras[0], o), Catch::Contains("missing.png"));
  scan.cameras[0].token = "";
  CHECK_THROWS_WITH(limoe::geometry::make_camera_view(scan, scan.cameras[0], o), Catch::Contains("no sample_data token"));
}

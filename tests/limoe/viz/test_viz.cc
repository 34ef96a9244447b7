// Pictures: palettes (published tables), error colours against a hand example, BEV pixels
// where the points are (decoded back from the PNG with OpenCV), painter's order by height.
#include <ATen/ATen.h>

#include <opencv2/imgcodecs.hpp>

#include <filesystem>

#include "limoe/data/image_io.h"
#include "limoe/data/label_map.h"
#include "limoe/viz/bev.h"
#include "limoe/viz/palette.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;

TEST_CASE("palettes: published colours, distinct generated ones, ignore last", "[viz][eval]") {
  const auto kitti = limoe::viz::class_palette(limoe::data::LabelMap::load("semantickitti"));
  REQUIRE(kitti.size() == 20);
  // semantic-kitti.yaml color_map (BGR): 10 car [245, 150, 100], 40 road [255, 0, 255], 70 vegetation [0, 175, 0].
  CHECK((kitti[0] == limoe::viz::Rgb{100, 150, 245}));
  CHECK((kitti[8] == limoe::viz::Rgb{255, 0, 255}));
  CHECK((kitti[14] == limoe::viz::Rgb{0, 175, 0}));
  CHECK((kitti[19] == limoe::viz::Rgb{0, 0, 0}));
  const auto nus = limoe::viz::class_palette(limoe::data::LabelMap::load("nuscenes"));
  REQUIRE(nus.size() == 17);
  CHECK((nus[0] == limoe::viz::Rgb{255, 120, 50}));  // barrier: nuscenes.yaml 1: [50, 120, 255]
  const auto gen = limoe::viz::class_palette(limoe::data::LabelMap::load("synthetic"));
  REQUIRE(gen.size() == 16);
  for (size_t a = 0; a + 1 < gen.size(); ++a)
    for (size_t b = a + 1; b + 1 < gen.size(); ++b) CHECK(gen[a] != gen[b]);
  const at::Tensor c = limoe::viz::colourize(at::tensor({8, 19, 0}, at::kLong), kitti);
  CHECK(at::equal(c, at::tensor({255, 0, 255, 0, 0, 0, 100, 150, 245}, at::kByte).view({3, 3})));
  CHECK_THROWS_WITH(limoe::viz::colourize(at::tensor({20}, at::kLong), kitti), Catch::Contains("20"));
}

TEST_CASE("error colours: correct grey, wrong red, ignored light grey", "[viz][eval]") {
  const at::Tensor pred = at::tensor({0, 1, 2, 2}, at::kLong), target = at::tensor({0, 2, 3, 2}, at::kLong);
  const at::Tensor e = limoe::viz::error_colours(pred, target, 3);
  const auto row = [&](int i) { return limoe::viz::Rgb{e[i][0].item<uint8_t>(), e[i][1].item<uint8_t>(), e[i][2].item<uint8_t>()}; };
  CHECK(row(0) == limoe::viz::kCorrectGrey);
  CHECK(row(1) == limoe::viz::kWrongRed);
  CHECK(row(2) == limoe::viz::kIgnoredGrey);
  CHECK(row(3) == limoe::viz::kCorrectGrey);
}

TEST_CASE("BEV picture: the PNG decodes and has each point's colour at its pixel, background elsewhere", "[viz][eval]") {
  limoe::viz::BevOptions o;
  o.range = 10;
  o.resolution = 0.5;  // 40 x 40
  // Three points; the 4th lies under the 1st (same x, y, lower z) and must be hidden; the 5th is outside.
  const at::Tensor pts = at::tensor({0.1f, 0.1f, 1.0f, 0.f, -9.9f, 9.9f, 0.0f, 0.f, 5.2f, -3.7f, 0.0f, 0.f,
                                     0.1f, 0.1f, -1.0f, 0.f, 30.0f, 0.0f, 0.0f, 0.f}).view({5, 4});
  const at::Tensor rgb = at::tensor({255, 0, 0, 0, 255, 0, 0, 0, 255, 9, 9, 9, 7, 7, 7}, at::kByte).view({5, 3});
  const at::Tensor img = limoe::viz::render_bev(pts, rgb, o);
  REQUIRE(img.sizes() == at::IntArrayRef({40, 40, 3}));
  const fs::path png = limoe::test::scratch_dir("bev") / "bev.png";
  limoe::data::write_image_png(png.string(), img);
  const cv::Mat m = cv::imread(png.string(), cv::IMREAD_COLOR);  // BGR
  REQUIRE(m.rows == 40);
  REQUIRE(m.cols == 40);
  // Expected pixels: col = floor((x + 10) / 0.5), row = floor((10 - y) / 0.5).
  const auto bgr = [&](int r, int c) { const auto v = m.at<cv::Vec3b>(r, c); return std::array<int, 3>{v[2], v[1], v[0]}; };
  CHECK((bgr(19, 20) == std::array<int, 3>{255, 0, 0}));  // (0.1, 0.1): the higher point wins
  CHECK((bgr(0, 0) == std::array<int, 3>{0, 255, 0}));    // (-9.9, 9.9)
  CHECK((bgr(27, 30) == std::array<int, 3>{0, 0, 255}));  // (5.2, -3.7)
  int coloured = 0;
  for (int r = 0; r < 40; ++r)
    for (int c = 0; c < 40; ++c) coloured += bgr(r, c) != std::array<int, 3>{255, 255, 255};
  CHECK(coloured == 3);
  int64_t row = 0, col = 0;
  CHECK_FALSE(limoe::viz::bev_pixel(30.0, 0.0, o, row, col));
  // Splats: radius 1 paints a 3 x 3 square.
  o.point_radius = 1;
  const at::Tensor big = limoe::viz::render_bev(pts.slice(0, 2, 3), rgb.slice(0, 2, 3), o);
  CHECK((big.view({-1, 3}).sum(1) != 3 * 255).sum().item<int64_t>() == 9);
}

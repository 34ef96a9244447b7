// The similarity pictures' pieces: viridis at and between its control points (matplotlib's
// published values), scalar colours, the query marker, the range-view picture at hand-computed
// pixels (docs/architecture.md §4 eq. 1) with the nearest point on top.
#include <ATen/ATen.h>

#include <cmath>

#include "limoe/viz/colormap.h"
#include "limoe/viz/range_image.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
namespace viz = limoe::viz;

viz::Rgb pixel_of(const at::Tensor& img, int64_t r, int64_t c) {
  return {img[r][c][0].item<uint8_t>(), img[r][c][1].item<uint8_t>(), img[r][c][2].item<uint8_t>()};
}

}  // namespace

TEST_CASE("viridis: control points, midpoints, clamping", "[viz][colormap]") {
  // matplotlib's viridis at 0, 0.25, 0.5, 0.75, 1 (#440154 #3b528b #21918c #5ec962 #fde725).
  CHECK(viz::viridis(0.0) == viz::Rgb{0x44, 0x01, 0x54});
  CHECK(viz::viridis(0.25) == viz::Rgb{0x3b, 0x52, 0x8b});
  CHECK(viz::viridis(0.5) == viz::Rgb{0x21, 0x91, 0x8c});
  CHECK(viz::viridis(0.75) == viz::Rgb{0x5e, 0xc9, 0x62});
  CHECK(viz::viridis(1.0) == viz::Rgb{0xfd, 0xe7, 0x25});
  // Half-way between the first two stops: (68+59)/2 = 63.5 -> 64, (1+82)/2 = 41.5 -> 42, 111.5 -> 112.
  CHECK(viz::viridis(0.125) == viz::Rgb{64, 42, 112});
  CHECK(viz::viridis(-3.0) == viz::viridis(0.0));
  CHECK(viz::viridis(7.0) == viz::viridis(1.0));
  CHECK(viz::viridis(std::nan("")) == viz::viridis(0.0));
  const at::Tensor c = viz::scalar_colours(at::tensor({-1.0f, 0.0f, 1.0f}), -1.0, 1.0);
  CHECK(c.sizes() == at::IntArrayRef({3, 3}));
  CHECK(pixel_of(c.view({1, 3, 3}), 0, 1) == viz::viridis(0.5));
  CHECK(pixel_of(c.view({1, 3, 3}), 0, 2) == viz::viridis(1.0));
  CHECK_THROWS_WITH(viz::scalar_colours(at::zeros({2}), 1.0, 1.0), Catch::Contains("must be below"));
}

TEST_CASE("mark_pixel: square outline and cross, clipped at the border", "[viz][colormap]") {
  at::Tensor img = at::zeros({9, 9, 3}, at::kByte);
  viz::mark_pixel(img, 4, 4, 2, viz::kMarkerRed);
  CHECK(pixel_of(img, 2, 2) == viz::kMarkerRed);  // corner of the outline
  CHECK(pixel_of(img, 4, 4) == viz::kMarkerRed);  // centre of the cross
  CHECK(pixel_of(img, 3, 3) == viz::Rgb{0, 0, 0});  // inside the square, off the cross
  CHECK(pixel_of(img, 1, 4) == viz::Rgb{0, 0, 0});  // beyond the radius
  // 16 outline pixels + 4 cross pixels off the outline's rows and columns (rows/cols 3 and 5)
  CHECK((img.select(2, 0) == 255).sum().item<int64_t>() == 16 + 4 + 1);
  at::Tensor edge = at::zeros({4, 4, 3}, at::kByte);
  viz::mark_pixel(edge, 0, 0, 3, viz::kMarkerRed);  // mostly outside: no throw
  CHECK(pixel_of(edge, 0, 0) == viz::kMarkerRed);
}

TEST_CASE("render_range_image: pixels by eq. 1, nearest point on top, row scale", "[viz][range]") {
  viz::RangeImageOptions o;  // 32 x 480, +10 / -30 deg, row_scale 4
  // (10, 0, 0): u = 0.5 W = 240, v = (1 - 30/40) 32 = 8. (0, 10, 0): atan2 = pi/2 -> u = 120.
  // pitch -20.5 deg: v = (1 - 9.5/40) 32 = 24.4 -> 24. A fourth point behind the first.
  const double t = std::tan(-20.5 * 3.14159265358979323846 / 180.0);
  const at::Tensor p = at::tensor({10.0f, 0.0f, 0.0f, 0.0f, 0.0f, 10.0f, 0.0f, 0.0f, 5.0f, 0.0f,
                                   static_cast<float>(5.0 * t), 0.0f, 20.0f, 0.0f, 0.0f, 0.0f})
                           .view({4, 4});
  const at::Tensor colours = at::tensor({10, 10, 10, 20, 20, 20, 30, 30, 30, 40, 40, 40}, at::kByte).view({4, 3});
  const at::Tensor img = viz::render_range_image(p, colours, o);
  REQUIRE(img.sizes() == at::IntArrayRef({128, 480, 3}));
  for (int64_t k = 0; k < 4; ++k) CHECK(pixel_of(img, 8 * 4 + k, 240) == viz::Rgb{10, 10, 10});  // near beats far
  CHECK(pixel_of(img, 8 * 4, 120) == viz::Rgb{20, 20, 20});
  CHECK(pixel_of(img, 24 * 4 + 3, 240) == viz::Rgb{30, 30, 30});
  CHECK(pixel_of(img, 0, 0) == viz::Rgb{0, 0, 0});
  CHECK((img.sum(2) > 0).sum().item<int64_t>() == 3 * 4);
  int64_t row = 0, col = 0;
  viz::range_image_pixel(10, 0, 0, o, row, col);
  CHECK(row == 8 * 4 + 2);
  CHECK(col == 240);
  o.row_scale = 0;
  CHECK_THROWS_WITH(viz::render_range_image(p, colours, o), Catch::Contains("row_scale"));
}

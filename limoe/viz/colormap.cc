// viridis control points, scalar colours, the query marker.
#include "limoe/viz/colormap.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace limoe::viz {
namespace {

constexpr std::array<std::array<double, 3>, 5> kViridisStops{{
    {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}}};

}  // namespace

Rgb viridis(double t) {
  if (!(t > 0)) t = 0;  // NaN too
  if (t > 1) t = 1;
  const double x = t * static_cast<double>(kViridisStops.size() - 1);
  const size_t k = std::min<size_t>(static_cast<size_t>(x), kViridisStops.size() - 2);
  const double f = x - static_cast<double>(k);
  Rgb c{};
  for (size_t i = 0; i < 3; ++i)
    c[i] = static_cast<uint8_t>(std::lround(kViridisStops[k][i] + f * (kViridisStops[k + 1][i] - kViridisStops[k][i])));
  return c;
}

at::Tensor scalar_colours(const at::Tensor& values, double lo, double hi) {
  TORCH_CHECK(values.defined() && values.dim() == 1, "scalar_colours: values must be [N]");
  TORCH_CHECK(lo < hi, "scalar_colours: lo (", lo, ") must be below hi (", hi, ")");
  const at::Tensor v = values.to(at::kDouble).contiguous();
  const int64_t n = v.size(0);
  at::Tensor out = at::empty({n, 3}, at::kByte);
  const double* pv = v.data_ptr<double>();
  uint8_t* po = out.data_ptr<uint8_t>();
  for (int64_t i = 0; i < n; ++i) {
    const Rgb c = viridis((pv[i] - lo) / (hi - lo));
    po[3 * i] = c[0], po[3 * i + 1] = c[1], po[3 * i + 2] = c[2];
  }
  return out;
}

void mark_pixel(at::Tensor& image, int64_t row, int64_t col, int64_t radius, Rgb colour) {
  TORCH_CHECK(image.dim() == 3 && image.size(2) == 3 && image.scalar_type() == at::kByte && image.is_contiguous(),
              "mark_pixel: image must be a contiguous [H, W, 3] uint8 tensor");
  const int64_t h = image.size(0), w = image.size(1);
  uint8_t* im = image.data_ptr<uint8_t>();
  const auto put = [&](int64_t y, int64_t x) {
    if (y < 0 || y >= h || x < 0 || x >= w) return;
    uint8_t* p = im + 3 * (y * w + x);
    p[0] = colour[0], p[1] = colour[1], p[2] = colour[2];
  };
  for (int64_t d = -radius; d <= radius; ++d) {
    put(row - radius, col + d), put(row + radius, col + d), put(row + d, col - radius), put(row + d, col + radius);
    put(row, col + d), put(row + d, col);
  }
}

}  // namespace limoe::viz

// BEV rendering: painter's order by height, square splats, plain RGB buffer.
#include "limoe/viz/bev.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

namespace limoe::viz {
namespace {

int64_t side(const BevOptions& o) {
  TORCH_CHECK(o.range > 0 && o.resolution > 0, "render_bev: range and resolution must be > 0");
  const int64_t s = std::llround(2.0 * o.range / o.resolution);
  TORCH_CHECK(s >= 1 && s <= 16384, "render_bev: picture side ", s, " px outside [1, 16384] (range / resolution)");
  return s;
}

}  // namespace

bool bev_pixel(double x, double y, const BevOptions& o, int64_t& row, int64_t& col) {
  const int64_t s = side(o);
  const double c = std::floor((x + o.range) / o.resolution), r = std::floor((o.range - y) / o.resolution);
  if (!(c >= 0 && c < static_cast<double>(s) && r >= 0 && r < static_cast<double>(s))) return false;
  row = static_cast<int64_t>(r);
  col = static_cast<int64_t>(c);
  return true;
}

at::Tensor render_bev(const at::Tensor& points, const at::Tensor& colours, const BevOptions& o) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "render_bev: points must be [N, >= 3], got ", points.sizes());
  TORCH_CHECK(colours.dim() == 2 && colours.size(1) == 3 && colours.size(0) == points.size(0) &&
                  colours.scalar_type() == at::kByte,
              "render_bev: colours must be [N, 3] uint8 for ", points.size(0), " points, got ", colours.sizes(), " ",
              colours.scalar_type());
  TORCH_CHECK(o.point_radius >= 0, "render_bev: point_radius must be >= 0");
  const int64_t s = side(o);
  at::Tensor img = at::empty({s, s, 3}, at::kByte);
  uint8_t* im = img.data_ptr<uint8_t>();
  for (int64_t i = 0; i < s * s; ++i) im[3 * i] = o.background[0], im[3 * i + 1] = o.background[1], im[3 * i + 2] = o.background[2];
  const at::Tensor p = points.to(at::kFloat).contiguous();
  const at::Tensor c = colours.contiguous();
  const int64_t n = p.size(0), d = p.size(1);
  const float* pp = p.data_ptr<float>();
  const uint8_t* cc = c.data_ptr<uint8_t>();
  // Painter's order: low to high, so roofs and poles stay visible over the ground (stable for ties).
  std::vector<int64_t> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return pp[a * d + 2] < pp[b * d + 2]; });
  const int64_t r = o.point_radius;
  for (int64_t i : order) {
    int64_t row = 0, col = 0;
    if (!std::isfinite(pp[i * d]) || !std::isfinite(pp[i * d + 1])) continue;
    if (!bev_pixel(pp[i * d], pp[i * d + 1], o, row, col)) continue;
    for (int64_t y = std::max<int64_t>(0, row - r); y <= std::min<int64_t>(s - 1, row + r); ++y)
      for (int64_t x = std::max<int64_t>(0, col - r); x <= std::min<int64_t>(s - 1, col + r); ++x) {
        uint8_t* px = im + 3 * (y * s + x);
        px[0] = cc[3 * i], px[1] = cc[3 * i + 1], px[2] = cc[3 * i + 2];
      }
  }
  return img;
}

}  // namespace limoe::viz

// Range-view rendering: ops::range_project, far-to-near painting, rows repeated row_scale times.
#include "limoe/viz/range_image.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <numeric>
#include <vector>

#include "ops/range_project.h"

namespace limoe::viz {
namespace {

void check_range_options(const RangeImageOptions& o) {
  TORCH_CHECK(o.height >= 1 && o.height <= 4096 && o.width >= 1 && o.width <= 16384,
              "render_range_image: height / width ", o.height, " x ", o.width, " outside [1, 4096] x [1, 16384]");
  TORCH_CHECK(o.row_scale >= 1 && o.row_scale <= 64, "render_range_image: row_scale ", o.row_scale, " outside [1, 64]");
  TORCH_CHECK(o.fov_up > o.fov_down, "render_range_image: fov_up must be above fov_down");
}

}  // namespace

at::Tensor render_range_image(const at::Tensor& points, const at::Tensor& colours, const RangeImageOptions& o) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "render_range_image: points must be [N, >= 3], got ",
              points.sizes());
  TORCH_CHECK(colours.dim() == 2 && colours.size(1) == 3 && colours.size(0) == points.size(0) &&
                  colours.scalar_type() == at::kByte,
              "render_range_image: colours must be [N, 3] uint8 for ", points.size(0), " points");
  check_range_options(o);
  const int64_t h = o.height * o.row_scale, w = o.width;
  at::Tensor img = at::empty({h, w, 3}, at::kByte);
  uint8_t* im = img.data_ptr<uint8_t>();
  for (int64_t i = 0; i < h * w; ++i) im[3 * i] = o.background[0], im[3 * i + 1] = o.background[1], im[3 * i + 2] = o.background[2];
  if (points.size(0) == 0) return img;
  const auto [rows_t, cols_t, depth_t] =
      ops::range_project(points.slice(1, 0, 3).to(at::kFloat).contiguous(), o.height, o.width, o.fov_up, o.fov_down);
  const at::Tensor rows = rows_t.contiguous(), cols = cols_t.contiguous(), depth = depth_t.to(at::kFloat).contiguous();
  const int64_t* pr = rows.data_ptr<int64_t>();
  const int64_t* pc = cols.data_ptr<int64_t>();
  const float* pd = depth.data_ptr<float>();
  const at::Tensor c = colours.contiguous();
  const uint8_t* cc = c.data_ptr<uint8_t>();
  std::vector<int64_t> order(static_cast<size_t>(points.size(0)));
  std::iota(order.begin(), order.end(), 0);
  // Far to near (stable for ties): the nearest point of a pixel is drawn last.
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return pd[a] > pd[b]; });
  for (int64_t i : order)
    for (int64_t k = 0; k < o.row_scale; ++k) {
      uint8_t* px = im + 3 * ((pr[i] * o.row_scale + k) * w + pc[i]);
      px[0] = cc[3 * i], px[1] = cc[3 * i + 1], px[2] = cc[3 * i + 2];
    }
  return img;
}

void range_image_pixel(double x, double y, double z, const RangeImageOptions& o, int64_t& row, int64_t& col) {
  check_range_options(o);
  const at::Tensor p = at::tensor({x, y, z}, at::kDouble).view({1, 3});
  const auto [r, c, d] = ops::range_project(p, o.height, o.width, o.fov_up, o.fov_down);
  row = r.item<int64_t>() * o.row_scale + o.row_scale / 2;
  col = c.item<int64_t>();
}

}  // namespace limoe::viz

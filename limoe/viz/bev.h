// Bird's-eye-view pictures of a coloured point cloud (the paper's qualitative figures: predictions
// and error maps seen from above). Not for: choosing colours (palette.h) or range-view images.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>

#include "limoe/viz/palette.h"

namespace limoe::viz {

struct BevOptions {
  double range = 50.0;       // metres shown on each side of the sensor (square picture)
  double resolution = 0.1;   // metres per pixel
  int point_radius = 0;      // 0: one pixel per point; r: a (2r+1)^2 square
  Rgb background{255, 255, 255};
};

// points: [N, >= 3] float32 (x, y, z, ...); colours: [N, 3] uint8 RGB. Returns [H, W, 3] uint8
// RGB with H = W = round(2 * range / resolution): +x to the right, +y up, the sensor in the
// centre; higher points are drawn over lower ones; points outside the square are left out.
at::Tensor render_bev(const at::Tensor& points, const at::Tensor& colours, const BevOptions& options = {});

// Pixel (row, col) of a point at (x, y) in render_bev's picture; false when outside it.
bool bev_pixel(double x, double y, const BevOptions& options, int64_t& row, int64_t& col);

}  // namespace limoe::viz

// Range-view pictures of a coloured point cloud: every point at its range-image pixel
// (docs/architecture.md §4 eq. 1, ops::range_project), the nearest point of a pixel on top.
// Not for: the range image a backbone computes (backbones/frnet.h) or colours (colormap.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

#include "limoe/viz/palette.h"

namespace limoe::viz {

struct RangeImageOptions {
  int64_t height = 32;      // beams (rows of the range image); nuScenes defaults, as FRNet's
  int64_t width = 480;      // azimuth columns
  double fov_up = 10.0;     // degrees
  double fov_down = -30.0;  // degrees
  int64_t row_scale = 4;    // each range-image row drawn this many pixels tall (32 rows are thin)
  Rgb background{0, 0, 0};
};

// points: [N, >= 3] float32; colours: [N, 3] uint8. Returns [height * row_scale, width, 3] uint8;
// where several points share a pixel the nearest one is drawn; empty pixels are the background.
at::Tensor render_range_image(const at::Tensor& points, const at::Tensor& colours, const RangeImageOptions& options = {});

// The picture pixel (row of the scaled picture: the centre of the range row's band, col) of a
// point at (x, y, z) in render_range_image's picture.
void range_image_pixel(double x, double y, double z, const RangeImageOptions& options, int64_t& row, int64_t& col);

}  // namespace limoe::viz

// A perceptual colormap for scalar maps (feature similarity, the paper's qualitative figures) and
// a marker to point at one pixel. Not for: class colours (palette.h) or drawing clouds (bev.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

#include "limoe/viz/palette.h"

namespace limoe::viz {

// Viridis through five of its published control points, t = 0, 0.25, 0.5, 0.75, 1:
// (68,1,84) (59,82,139) (33,145,140) (94,201,98) (253,231,37), linear in RGB between them and
// rounded to the nearest integer. t is clamped to [0, 1] (NaN gives the t = 0 colour).
Rgb viridis(double t);

// values: [N] float. Each value v becomes viridis((v - lo) / (hi - lo)); lo < hi required.
// Returns [N, 3] uint8.
at::Tensor scalar_colours(const at::Tensor& values, double lo, double hi);

// Marks pixel (row, col) of an [H, W, 3] uint8 picture in place: the outline of a
// (2 radius + 1)^2 square and its centre cross in `colour`, clipped to the picture.
void mark_pixel(at::Tensor& image, int64_t row, int64_t col, int64_t radius, Rgb colour);

inline constexpr Rgb kMarkerRed{255, 0, 0};

}  // namespace limoe::viz

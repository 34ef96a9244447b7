// The 2D side of stage-1 pooling in one pass: the mean, over every pixel of each superpixel, of
// the L2-normalised bilinear (align_corners) upsampling of a low-resolution embedding map. Equal
// to Head2d's full-resolution map followed by segment_mean, without materialising the
// [V, D, H, W] maps (about 300 MB per 12 views at 224x448x64) or their gradients.
// Not for: the 3D side (superpixel_pooling.h) or maps that are not upsampled this way.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace limoe::stages {

// lowres [V, D, h, w] float32: embeddings before normalisation (the 2D head's 1x1 conv output).
// pixel_ids [V, H, W] int64 in [0, total): superpixel id of every full-resolution pixel; the ids
//   of different views should be disjoint (global ids are), which lets views run in parallel.
// Returns [total, D]: for id s, mean_{pixels p of s} u_p / max(||u_p||, 1e-12) where u is the
// bilinear upsampling of lowres to H x W with align_corners = true; 0 for an id without pixels.
// Differentiable in lowres (custom backward, recomputing u); bit-identical for any thread count.
at::Tensor upsampled_normalized_segment_mean(const at::Tensor& lowres, const at::Tensor& pixel_ids, int64_t total);

}  // namespace limoe::stages

// Stage-1 camera views: an image resized to the network size, its superpixels, and the pairs
// (point, pixel) that tie the scan to it. Not for: the contrastive loss or feature pooling.
#pragma once

#include <ATen/core/Tensor.h>

#include <array>

#include "limoe/data/scan.h"
#include "limoe/geometry/superpixels.h"

namespace limoe::geometry {

struct PairingOptions {
  int64_t height = 224;        // network image size (LiMoE: a plain resize of the full image)
  int64_t width = 448;
  double min_depth = 1.0;      // points closer to the camera than this are not paired
  // true (LiMoE / SLidR): keep 0 < u < W - 1, 0 < v < H - 1, pixel = round(u) at full size, then
  // round(pixel * scale) clamped to size - 1 at the network size. false (this project's earlier
  // rule): the devkit's 1 < u < W - 1, 1 < v < H - 1 and floor(u * scale).
  bool upstream_pixels = true;
  SuperpixelOptions superpixels;
  // false: leave CameraView::superpixels undefined (the caller has them cached, or needs none).
  bool compute_superpixels = true;
  std::array<float, 3> mean{0.485f, 0.456f, 0.406f};  // ImageNet normalisation of the encoder
  std::array<float, 3> stddev{0.229f, 0.224f, 0.225f};
};

struct CameraView {
  at::Tensor image;        // [3, h, w] float32: normalised RGB at the network size
  at::Tensor superpixels;  // [h, w] int64: SLIC ids 0..S-1
  int64_t num_superpixels = 0;
  at::Tensor point_index;  // [M] int64: paired point rows of the scan
  at::Tensor rows;         // [M] int64: pixel row at the network size
  at::Tensor cols;         // [M] int64: pixel column at the network size
  at::Tensor class_mask;   // [h, w] int64 train ids at the network size (undefined if the camera has none)
};

// Projects the scan into `camera` (depth > min_depth, the margins of `upstream_pixels`), resizes the image
// bilinearly and the mask nearest, computes superpixels (on the resized image, or at full
// resolution and resized nearest with SuperpixelOptions::full_resolution), and rescales the pairs. The camera must hold its image. Throws naming scan.source otherwise.
CameraView make_camera_view(const data::Scan& scan, const data::Camera& camera, const PairingOptions& options);

// The pairs alone: projects points [N, >= 3] into `camera` (depth > min_depth, the margins of `upstream_pixels`) and
// sets view.point_index, rows and cols at the network size, as make_camera_view does; no pixel is
// read (the camera needs its size only). Stage 1's dense multi-sweep cloud pairs with the key
// frame's views this way.
void set_view_pairs(CameraView& view, const at::Tensor& points, const data::Camera& camera, const PairingOptions& options);

// Mirrors a view left-right in place of a copy: image, superpixels, mask and pair columns.
CameraView flip_horizontal(const CameraView& view);

}  // namespace limoe::geometry

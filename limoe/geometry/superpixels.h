// SLIC superpixels of camera images (OpenCV ximgproc), the 2D segments of stage-1 pretraining.
// Not for: pooling features over the segments (ops/segment_mean.h) or pairing points to pixels.
#pragma once

#include <ATen/core/Tensor.h>

namespace limoe::geometry {

struct SuperpixelOptions {
  int num_segments = 150;   // target count (SLidR / LiMoE: 150)
  double ruler = 10.0;      // SLIC compactness on Lab values (OpenCV's scale)
  double blur_sigma = 3.0;  // Gaussian pre-smoothing, as the reference (skimage sigma = 3)
  int iterations = 10;
  int min_element_percent = 25;  // enforceLabelConnectivity: merge segments smaller than this % of the region
  // false: OpenCV SLIC on the image resized to the network size (ruler, min_element_percent), ~30x
  // cheaper. true: SLidR's / LiMoE's segments: skimage-style SLIC on the full camera image
  // (slic_full_resolution.h with num_segments, compactness, blur_sigma as its sigma, iterations),
  // then resized nearest to the network size (image_pairing.h).
  bool full_resolution = false;
  double compactness = 6.0;  // full_resolution only: skimage's compactness on CIE-Lab
  // Non-empty: no SLIC at all; read upstream's precomputed segments "<dir>/<camera token>.png"
  // (the files the SLidR and LiMoE data docs distribute: one 8- or 16-bit id image per camera
  // sample_data token at the camera's full size), resized nearest to the network size.
  std::string precomputed_dir;
};

// image: [H, W, 3] uint8 RGB. Returns [H, W] int64 segment ids 0..S-1, consecutive, numbered in
// raster order of their first pixel (deterministic). Throws on a bad shape or dtype.
at::Tensor slic_superpixels(const at::Tensor& image, const SuperpixelOptions& options = {});

}  // namespace limoe::geometry

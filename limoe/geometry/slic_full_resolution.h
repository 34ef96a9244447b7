// SLIC as SLidR / LiMoE computed their superpixels: scikit-image's slic (0.19 semantics) on the
// full-resolution camera image, written here from the algorithm (docs/upstream.md 5.1). Not for:
// the fast OpenCV path on the resized image (superpixels.h) or reading upstream's PNGs.
#pragma once

#include <ATen/core/Tensor.h>

namespace limoe::geometry {

struct FullResolutionSlicOptions {
  int num_segments = 150;     // SLidR / LiMoE: 150 (the grid gives fewer seeds: 144 on 1600x900)
  double compactness = 6.0;   // on CIE-Lab (L in [0, 100]), as skimage
  double sigma = 3.0;         // Gaussian on the Lab image, truncated at 4 sigma, reflected borders
  int iterations = 10;
  double min_size_factor = 0.5;  // connected pieces below this share of the mean segment merge
  double max_size_factor = 3.0;  // a flood fill stops at this share (skimage's cap, kept)
};

// image: [H, W, 3] uint8 RGB. Returns [H, W] int64 ids 0..S-1 numbered in raster order of their
// first pixel, the same labelling as skimage.segmentation.slic(image, n_segments, compactness,
// sigma, start_label=0) up to floating-point ties. Steps: scale to [0, 1] by the image's min and
// max; sRGB -> CIE-Lab (D65, 2 deg); Gaussian blur; divide by compactness; seeds on skimage's
// regular grid (colour 0 at the start); `iterations` rounds of assignment within +-2 grid steps
// (distance = colour^2 + spatial^2 / step^2, the first seed wins ties) and mean updates (a seed
// left empty stays empty); then 4-connected pieces in raster order, a piece smaller than
// min_size_factor * H * W / seeds taking the label of the last labelled neighbour its flood fill met.
at::Tensor slic_full_resolution(const at::Tensor& image, const FullResolutionSlicOptions& options = {});

// [H, W] int64 ids resized with nearest neighbours (src = floor(dst * in / out), as
// torch.nn.functional.interpolate(mode="nearest")), then renumbered 0..S'-1 in raster order
// (segments that lose every pixel disappear).
at::Tensor resize_segments_nearest(const at::Tensor& ids, int64_t height, int64_t width);

}  // namespace limoe::geometry

// The two projection heads of stage 1: the 2D head (1x1 conv to D + bilinear upsample) on the
// frozen image encoder and the 3D head (Linear to D) on the backbone, both L2-normalised per
// row / pixel. Not for: pooling or the loss (superpixel_pooling.h, losses/).
#pragma once

#include <torch/torch.h>

#include <cstdint>

namespace limoe::stages {

// docs/upstream.md 1.2 UpsampleHead: Conv2d 1x1 (in -> dim, with bias), bilinear upsampling with
// align_corners = true to the image size, then L2 normalisation over channels.
class Head2dImpl : public torch::nn::Module {
 public:
  Head2dImpl(int64_t in_channels, int64_t dim);
  // feats [V, in, h, w] float -> [V, dim, height, width], unit norm along dim 1.
  torch::Tensor forward(const torch::Tensor& feats, int64_t height, int64_t width);
  // The same maps pooled per superpixel without building them (fused_pool_2d.h):
  // pixel_ids [V, height, width] int64 global ids -> [total, dim], the mean of forward()'s
  // unit vectors over each superpixel's pixels.
  torch::Tensor pool(const torch::Tensor& feats, const torch::Tensor& pixel_ids, int64_t total);
  torch::nn::Conv2d proj{nullptr};
};
TORCH_MODULE(Head2d);

// docs/upstream.md 1.2 LinearHead (dropout 0): Linear(in -> dim), then L2 normalisation per row.
class Head3dImpl : public torch::nn::Module {
 public:
  Head3dImpl(int64_t in_channels, int64_t dim);
  // feats [R, in] float -> [R, dim], unit norm rows.
  torch::Tensor forward(const torch::Tensor& feats);
  torch::nn::Linear proj{nullptr};
};
TORCH_MODULE(Head3d);

// x / max(||x||_2, 1e-12) along `dim` (torch.nn.functional.normalize, as the released code).
torch::Tensor l2_normalize(const torch::Tensor& x, int64_t dim);

}  // namespace limoe::stages

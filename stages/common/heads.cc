// Head2d and Head3d.
#include "stages/common/heads.h"

#include "stages/common/fused_pool_2d.h"

namespace limoe::stages {

torch::Tensor l2_normalize(const torch::Tensor& x, int64_t dim) {
  return torch::nn::functional::normalize(x, torch::nn::functional::NormalizeFuncOptions().p(2).dim(dim).eps(1e-12));
}

Head2dImpl::Head2dImpl(int64_t in_channels, int64_t dim) {
  TORCH_CHECK(in_channels > 0 && dim > 0, "Head2d: channels must be > 0, got ", in_channels, " -> ", dim);
  proj = register_module("proj", torch::nn::Conv2d(torch::nn::Conv2dOptions(in_channels, dim, 1).bias(true)));
}

torch::Tensor Head2dImpl::forward(const torch::Tensor& feats, int64_t height, int64_t width) {
  TORCH_CHECK(feats.dim() == 4, "Head2d: feats must be [V, C, h, w], got ", feats.sizes());
  torch::Tensor x = proj->forward(feats);
  if (x.size(2) != height || x.size(3) != width)
    x = torch::nn::functional::interpolate(x, torch::nn::functional::InterpolateFuncOptions()
                                                  .size(std::vector<int64_t>{height, width})
                                                  .mode(torch::kBilinear)
                                                  .align_corners(true));
  return l2_normalize(x, 1);
}

torch::Tensor Head2dImpl::pool(const torch::Tensor& feats, const torch::Tensor& pixel_ids, int64_t total) {
  TORCH_CHECK(feats.dim() == 4, "Head2d: feats must be [V, C, h, w], got ", feats.sizes());
  // The 1x1 conv commutes with bilinear upsampling (both linear, the weights of each output
  // pixel sum to 1), so it runs at the encoder's resolution.
  return upsampled_normalized_segment_mean(proj->forward(feats), pixel_ids, total);
}

Head3dImpl::Head3dImpl(int64_t in_channels, int64_t dim) {
  TORCH_CHECK(in_channels > 0 && dim > 0, "Head3d: channels must be > 0, got ", in_channels, " -> ", dim);
  proj = register_module("proj", torch::nn::Linear(in_channels, dim));
}

torch::Tensor Head3dImpl::forward(const torch::Tensor& feats) {
  TORCH_CHECK(feats.dim() == 2, "Head3d: feats must be [R, C], got ", feats.sizes());
  return l2_normalize(proj->forward(feats), 1);
}

}  // namespace limoe::stages

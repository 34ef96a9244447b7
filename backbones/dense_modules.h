// Dense (2D image and per-point) building blocks: conv-BN-activation, the ResNet BasicBlock and
// the point layer. Not for: sparse tensors (backbones/sparse_modules.h) or whole nets.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "backbones/backbone.h"

namespace limoe::backbones {

enum class Act { kNone, kReLU, kHSwish, kSigmoid };

// Conv2d (no bias) + BN + activation ("ConvModule").
class ConvBn2dImpl : public torch::nn::Module {
 public:
  ConvBn2dImpl(int64_t in, int64_t out, int64_t kernel, int64_t stride, Act act, double eps,
               double momentum, int64_t dilation = 1);
  at::Tensor forward(const at::Tensor& x, ForwardStats* stats = nullptr);
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
  Act act;
};
TORCH_MODULE(ConvBn2d);

// ResNet BasicBlock with HSwish; 1x1 stride-s projection when the shape changes.
class BasicBlock2dImpl : public torch::nn::Module {
 public:
  BasicBlock2dImpl(int64_t in, int64_t out, int64_t stride, double eps, double momentum);
  at::Tensor forward(const at::Tensor& x, ForwardStats* stats = nullptr);
  ConvBn2d conv1{nullptr}, conv2{nullptr}, downsample{nullptr};
};
TORCH_MODULE(BasicBlock2d);

// Linear + optional BN1d + optional ReLU (the point layers).
class PointLayerImpl : public torch::nn::Module {
 public:
  PointLayerImpl(int64_t in, int64_t out, bool bias, bool norm, bool relu, double eps, double momentum);
  at::Tensor forward(const at::Tensor& x, ForwardStats* stats = nullptr);
  torch::nn::Linear linear{nullptr};
  torch::nn::BatchNorm1d bn{nullptr};
  bool relu;
};
TORCH_MODULE(PointLayer);

at::Tensor activate(const at::Tensor& x, Act act);

}  // namespace limoe::backbones

// Dense (2D image and per-point) building blocks: conv-BN-activation, the ResNet BasicBlock and
// the point layer. Not for: sparse tensors (backbones/sparse_modules.h) or whole nets.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <vector>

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
  // The layer on the column concatenation of `parts` ([N, K_i] each, any strides, float32 or
  // bfloat16). In inference (inference_mode) the concatenation is never made: ops::dense_linear
  // reads the parts where they are, on the AVX-512 / AVX512_BF16 tile kernels, and returns
  // float32 whatever the weight's dtype. Training concatenates and runs torch::nn::Linear.
  at::Tensor forward_parts(const std::vector<at::Tensor>& parts, ForwardStats* stats = nullptr);
  torch::nn::Linear linear{nullptr};
  torch::nn::BatchNorm1d bn{nullptr};
  bool relu;
};
TORCH_MODULE(PointLayer);

at::Tensor activate(const at::Tensor& x, Act act);
// In place on x (inference only: x must be a fresh tensor nobody else holds).
at::Tensor activate_(at::Tensor& x, Act act);

// `linear` on the column concatenation of `parts` in inference, on ops::dense_linear: a bf16
// layer takes fp32 or bf16 parts (rounded inside the op), an fp32 one gets fp32 parts; float32
// result. Shared by FRNet's point layers and SPVCNN's point MLPs.
at::Tensor linear_inference(torch::nn::LinearImpl& linear, const std::vector<at::Tensor>& parts);

// Eval mode with autograd off: layers may then work in place on their own fresh outputs. Why:
// every fresh activation map costs page faults here (docs/toolchain.md trap 9), and FRNet's maps are
// tens of MiB each.
bool inference_mode(const torch::nn::Module& m);

// Eval-mode BatchNorm in place on x ([N, C, ...], channels in dim 1), with the running statistics.
// Same arithmetic as ATen's CPU inference kernel: x * alpha + beta, alpha = w / sqrt(var + eps),
// beta = b - mean * alpha.
template <typename BatchNorm>
at::Tensor& batch_norm_eval_(at::Tensor& x, const BatchNorm& bn) {
  std::vector<int64_t> shape(static_cast<size_t>(x.dim()), 1);
  shape[1] = x.size(1);
  at::Tensor alpha = (bn.running_var + bn.options.eps()).sqrt().reciprocal();
  if (bn.weight.defined()) alpha.mul_(bn.weight);
  at::Tensor beta = bn.bias.defined() ? bn.bias - bn.running_mean * alpha : -(bn.running_mean * alpha);
  return x.mul_(alpha.view(shape)).add_(beta.view(shape));
}

}  // namespace limoe::backbones

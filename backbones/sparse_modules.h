// nn modules on SparseTensor: SparseConv3d (+ transposed), sparse BatchNorm / ReLU, the
// conv-BN-ReLU unit, the ResNet BasicBlock and a sequential container.
// Not for: kernel maps (backbones/sparse_tensor.h) or whole networks (minkunet.h, spvcnn.h).
#pragma once

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "backbones/sparse_tensor.h"

namespace limoe::backbones {

// Any module that maps a SparseTensor to a SparseTensor.
class SparseModule : public torch::nn::Module {
 public:
  virtual SparseTensor forward(const SparseTensor& x) = 0;
};

struct SparseConv3dOptions {
  SparseConv3dOptions(int64_t in_channels, int64_t out_channels, int64_t kernel)
      : in_channels_(in_channels), out_channels_(out_channels), kernel_(kernel) {}
  TORCH_ARG(int64_t, in_channels);
  TORCH_ARG(int64_t, out_channels);
  TORCH_ARG(int64_t, kernel);
  TORCH_ARG(int64_t, stride) = 1;
  TORCH_ARG(int64_t, dilation) = 1;
  // Transposed: output on the level tensor_stride / stride (the encoder's coordinates).
  TORCH_ARG(bool, transposed) = false;
 public:
};

// Sparse 3D convolution, weight [K^3, Cin, Cout] (offset index k = (i*K + j)*K + l), no bias
// (every use is followed by BatchNorm). Kernel maps come from the input's shared cache.
class SparseConv3dImpl : public SparseModule {
 public:
  explicit SparseConv3dImpl(const SparseConv3dOptions& options);
  SparseTensor forward(const SparseTensor& x) override;
  void reset_parameters();

  SparseConv3dOptions options;
  at::Tensor weight;  // [K^3, Cin, Cout]
};
TORCH_MODULE(SparseConv3d);

// BatchNorm1d over the feature rows (parameters: bn.weight, bn.bias; buffers: running stats).
class SparseBatchNormImpl : public SparseModule {
 public:
  SparseBatchNormImpl(int64_t channels, double eps, double momentum);
  SparseTensor forward(const SparseTensor& x) override;
  torch::nn::BatchNorm1d bn{nullptr};
};
TORCH_MODULE(SparseBatchNorm);

class SparseReLUImpl : public SparseModule {
 public:
  SparseTensor forward(const SparseTensor& x) override;
};
TORCH_MODULE(SparseReLU);

// Norm settings shared by every BatchNorm of a net.
struct NormOptions {
  double eps = 1e-5;
  double momentum = 0.1;  // PyTorch convention: running = (1 - m) * running + m * batch
};

// conv -> BN -> ReLU (the "ConvModule" of the reference nets).
class SparseConvBlockImpl : public SparseModule {
 public:
  SparseConvBlockImpl(const SparseConv3dOptions& conv, const NormOptions& norm);
  SparseTensor forward(const SparseTensor& x) override;
  SparseConv3d conv{nullptr};
  SparseBatchNorm norm{nullptr};
};
TORCH_MODULE(SparseConvBlock);

// ResNet BasicBlock: conv3-BN-ReLU-conv3-BN + identity (or 1x1 conv + BN when channels
// change), then ReLU. Stride 1 always (the nets downsample with separate convs).
class SparseBasicBlockImpl : public SparseModule {
 public:
  SparseBasicBlockImpl(int64_t in_channels, int64_t out_channels, const NormOptions& norm);
  SparseTensor forward(const SparseTensor& x) override;
  SparseConv3d conv1{nullptr}, conv2{nullptr};
  SparseBatchNorm bn1{nullptr}, bn2{nullptr};
  SparseConv3d down_conv{nullptr};  // null when in == out
  SparseBatchNorm down_bn{nullptr};
};
TORCH_MODULE(SparseBasicBlock);

// Runs its children in order; children are named "0", "1", ...
class SparseSequentialImpl : public SparseModule {
 public:
  template <typename Holder>
  void push_back(const Holder& module) {
    std::shared_ptr<SparseModule> m = module.ptr();
    register_module(std::to_string(layers_.size()), m);
    layers_.push_back(std::move(m));
  }
  SparseTensor forward(const SparseTensor& x) override;
  size_t size() const { return layers_.size(); }

 private:
  std::vector<std::shared_ptr<SparseModule>> layers_;
};
TORCH_MODULE(SparseSequential);

}  // namespace limoe::backbones

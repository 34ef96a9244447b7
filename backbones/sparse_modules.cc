// Sparse nn modules over limoe::ops sparse convolution.
#include "backbones/sparse_modules.h"

#include <torch/torch.h>

#include <cmath>

#include "backbones/dense_modules.h"
#include "ops/sparse_conv.h"

namespace limoe::backbones {

SparseConv3dImpl::SparseConv3dImpl(const SparseConv3dOptions& o) : options(o) {
  TORCH_CHECK(o.in_channels() > 0 && o.out_channels() > 0, "SparseConv3d: channels must be > 0");
  TORCH_CHECK(o.kernel() >= 1 && o.stride() >= 1 && o.dilation() >= 1,
              "SparseConv3d: kernel, stride and dilation must be >= 1");
  TORCH_CHECK(!o.transposed() || o.stride() > 1, "SparseConv3d: a transposed conv needs stride > 1");
  const int64_t k3 = o.kernel() * o.kernel() * o.kernel();
  weight = register_parameter("weight", torch::empty({k3, o.in_channels(), o.out_channels()}));
  reset_parameters();
}

void SparseConv3dImpl::reset_parameters() {
  // Uniform(-b, b) with b = 1/sqrt(fan), fan over the side that sums (TorchSparse's choice).
  const int64_t k3 = weight.size(0);
  const double fan = static_cast<double>(k3) *
                     (options.transposed() ? options.out_channels() : options.in_channels());
  const double bound = 1.0 / std::sqrt(fan);
  torch::NoGradGuard no_grad;
  weight.uniform_(-bound, bound);
}

SparseTensor SparseConv3dImpl::forward(const SparseTensor& x) {
  TORCH_CHECK(x.feats.size(1) == options.in_channels(), "SparseConv3d: expected ",
              options.in_channels(), " input channels, got ", x.feats.size(1));
  ForwardStats* stats = x.cache->stats();
  // The layer computes in its weight's dtype (bf16 after backbones/precision.h): a no-op for fp32.
  const at::Tensor feats = x.feats.to(weight.scalar_type());
  if (options.kernel() == 1 && options.stride() == 1) {
    // A 1x1x1 conv is a plain matmul on the same coordinates: no map needed.
    if (stats) stats->multiply_adds += x.size() * options.in_channels() * options.out_channels();
    return x.with_feats(torch::mm(feats, weight[0]));
  }
  KernelMapKey key{x.stride, options.kernel(), options.stride(), options.dilation(),
                   options.transposed()};
  const ops::KernelMap& map = x.cache->kernel_map(key);
  at::Tensor out = ops::sparse_conv3d_mapped(feats, weight, map);
  if (stats)
    stats->multiply_adds += map.in_index.numel() * options.in_channels() * options.out_channels();
  SparseTensor y;
  y.cache = x.cache;
  y.feats = out;
  if (options.stride() == 1) {
    y.coords = x.coords;
    y.stride = x.stride;
  } else if (!options.transposed()) {
    y.stride = x.stride * options.stride();
    y.coords = x.cache->coords(y.stride);
  } else {
    y.stride = x.stride / options.stride();
    y.coords = x.cache->coords(y.stride);
  }
  TORCH_CHECK(y.coords.size(0) == out.size(0), "SparseConv3d: kernel map gives ", out.size(0),
              " rows for ", y.coords.size(0), " output coordinates");
  return y;
}

SparseBatchNormImpl::SparseBatchNormImpl(int64_t channels, double eps, double momentum) {
  bn = register_module(
      "bn", torch::nn::BatchNorm1d(torch::nn::BatchNorm1dOptions(channels).eps(eps).momentum(momentum)));
}

SparseTensor SparseBatchNormImpl::forward(const SparseTensor& x) { return x.with_feats(bn(x.feats)); }

SparseTensor SparseReLUImpl::forward(const SparseTensor& x) { return x.with_feats(torch::relu(x.feats)); }

SparseConvBlockImpl::SparseConvBlockImpl(const SparseConv3dOptions& c, const NormOptions& n) {
  conv = register_module("conv", SparseConv3d(c));
  norm = register_module("norm", SparseBatchNorm(c.out_channels(), n.eps, n.momentum));
}

SparseTensor SparseConvBlockImpl::forward(const SparseTensor& x) {
  if (inference_mode(*this)) {  // the conv output is fresh: BN and ReLU in place
    SparseTensor y = conv(x);
    torch::relu_(batch_norm_eval_(y.feats, *norm->bn));
    return y;
  }
  SparseTensor y = norm(conv(x));
  return y.with_feats(torch::relu(y.feats));
}

SparseBasicBlockImpl::SparseBasicBlockImpl(int64_t in, int64_t out, const NormOptions& n) {
  conv1 = register_module("conv1", SparseConv3d(SparseConv3dOptions(in, out, 3)));
  bn1 = register_module("bn1", SparseBatchNorm(out, n.eps, n.momentum));
  conv2 = register_module("conv2", SparseConv3d(SparseConv3dOptions(out, out, 3)));
  bn2 = register_module("bn2", SparseBatchNorm(out, n.eps, n.momentum));
  if (in != out) {
    down_conv = register_module("down_conv", SparseConv3d(SparseConv3dOptions(in, out, 1)));
    down_bn = register_module("down_bn", SparseBatchNorm(out, n.eps, n.momentum));
  }
}

SparseTensor SparseBasicBlockImpl::forward(const SparseTensor& x) {
  if (inference_mode(*this)) {  // every conv output below is fresh: BN, ReLU and the add in place
    SparseTensor h = conv1(x);
    torch::relu_(batch_norm_eval_(h.feats, *bn1->bn));
    h = conv2(h);
    batch_norm_eval_(h.feats, *bn2->bn);
    if (down_conv) {
      SparseTensor d = down_conv(x);
      h.feats.add_(batch_norm_eval_(d.feats, *down_bn->bn));
    } else {
      h.feats.add_(x.feats);
    }
    torch::relu_(h.feats);
    return h;
  }
  SparseTensor h = bn1(conv1(x));
  h = bn2(conv2(h.with_feats(torch::relu(h.feats))));
  at::Tensor identity = down_conv ? down_bn(down_conv(x)).feats : x.feats;
  return h.with_feats(torch::relu(h.feats + identity));
}

SparseTensor SparseSequentialImpl::forward(const SparseTensor& x) {
  SparseTensor y = x;
  for (const auto& m : layers_) y = m->forward(y);
  return y;
}

}  // namespace limoe::backbones

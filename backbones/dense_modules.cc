// Dense building blocks shared by FRNet and the small image encoder.
#include "backbones/dense_modules.h"

#include <torch/torch.h>

#include "ops/dense_linear.h"

namespace limoe::backbones {

at::Tensor activate(const at::Tensor& x, Act act) {
  switch (act) {
    case Act::kReLU: return torch::relu(x);
    case Act::kHSwish: return torch::hardswish(x);
    case Act::kSigmoid: return torch::sigmoid(x);
    case Act::kNone: break;
  }
  return x;
}

at::Tensor activate_(at::Tensor& x, Act act) {
  switch (act) {
    case Act::kReLU: return torch::relu_(x);
    case Act::kHSwish: return torch::hardswish_(x);
    case Act::kSigmoid: return torch::sigmoid_(x);
    case Act::kNone: break;
  }
  return x;
}

at::Tensor linear_inference(torch::nn::LinearImpl& linear, const std::vector<at::Tensor>& parts) {
  const bool bf16 = linear.weight.scalar_type() == at::kBFloat16;
  std::vector<at::Tensor> in;
  for (const at::Tensor& x : parts) in.push_back(bf16 || x.scalar_type() == at::kFloat ? x : x.to(at::kFloat));
  return ops::dense_linear(in, linear.weight,
                           linear.bias.defined() ? c10::optional<at::Tensor>(linear.bias) : c10::nullopt);
}

bool inference_mode(const torch::nn::Module& m) {
  return !m.is_training() && !at::GradMode::is_enabled();
}

ConvBn2dImpl::ConvBn2dImpl(int64_t in, int64_t out, int64_t k, int64_t stride, Act a, double eps,
                           double momentum, int64_t dilation)
    : act(a) {
  conv = register_module("conv", torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k)
                                                       .stride(stride)
                                                       .padding(dilation * (k / 2))
                                                       .dilation(dilation)
                                                       .bias(false)));
  bn = register_module("bn", torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(out).eps(eps).momentum(momentum)));
}

at::Tensor ConvBn2dImpl::forward(const at::Tensor& x, ForwardStats* stats) {
  at::Tensor y = conv(x.to(conv->weight.scalar_type()));  // computes in its weight's dtype (fp32 / bf16)
  if (stats) {
    const auto& o = conv->options;
    stats->multiply_adds += y.numel() * o.in_channels() * o.kernel_size()->at(0) * o.kernel_size()->at(1);
  }
  // y is the conv's own fresh output, so inference may overwrite it.
  if (inference_mode(*this)) return activate_(batch_norm_eval_(y, *bn), act);
  return activate(bn(y), act);
}

BasicBlock2dImpl::BasicBlock2dImpl(int64_t in, int64_t out, int64_t stride, double eps, double m) {
  conv1 = register_module("conv1", ConvBn2d(in, out, 3, stride, Act::kHSwish, eps, m));
  conv2 = register_module("conv2", ConvBn2d(out, out, 3, 1, Act::kNone, eps, m));
  if (stride != 1 || in != out)
    downsample = register_module("downsample", ConvBn2d(in, out, 1, stride, Act::kNone, eps, m));
}

at::Tensor BasicBlock2dImpl::forward(const at::Tensor& x, ForwardStats* stats) {
  at::Tensor y = conv2->forward(conv1->forward(x, stats), stats);
  at::Tensor identity = downsample ? downsample->forward(x, stats) : x;
  if (inference_mode(*this)) return torch::hardswish_(y.add_(identity));  // y: conv2's fresh output
  return torch::hardswish(y + identity);
}

PointLayerImpl::PointLayerImpl(int64_t in, int64_t out, bool bias, bool norm, bool r, double eps,
                               double m)
    : relu(r) {
  linear = register_module("linear", torch::nn::Linear(torch::nn::LinearOptions(in, out).bias(bias)));
  if (norm) bn = register_module("bn", torch::nn::BatchNorm1d(torch::nn::BatchNorm1dOptions(out).eps(eps).momentum(m)));
}

at::Tensor PointLayerImpl::forward(const at::Tensor& x, ForwardStats* stats) { return forward_parts({x}, stats); }

at::Tensor PointLayerImpl::forward_parts(const std::vector<at::Tensor>& parts, ForwardStats* stats) {
  const at::Tensor& w = linear->weight;
  if (inference_mode(*this)) {
    at::Tensor y = linear_inference(*linear, parts);
    if (stats) stats->multiply_adds += y.numel() * linear->options.in_features();
    if (bn) batch_norm_eval_(y, *bn);  // y is the op's fresh float32 output
    return relu ? torch::relu_(y) : y;
  }
  std::vector<at::Tensor> cast;
  for (const at::Tensor& x : parts) cast.push_back(x.to(w.scalar_type()));  // computes in its weight's dtype
  at::Tensor y = linear(cast.size() == 1 ? cast[0] : at::cat(cast, 1));
  if (stats) stats->multiply_adds += y.numel() * linear->options.in_features();
  if (bn) y = bn(y);
  return relu ? torch::relu(y) : y;
}

}  // namespace limoe::backbones

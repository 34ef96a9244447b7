// BatchNorm folding and the bf16 cast of the experts; the refusal when bf16 cannot run fast here.
#include "backbones/precision.h"

#include <torch/torch.h>

#include <cmath>
#include <cstdlib>
#include <set>
#include <stdexcept>

#include "backbones/dense_modules.h"
#include "backbones/frnet.h"
#include "backbones/sparse_modules.h"
#include "backbones/spvcnn.h"
#include "ops/cpu/tile_gemm.h"
#include "ops/kernel_map.h"

namespace limoe::backbones {
namespace {

// The variance that makes the eval-mode BatchNorm's scale 1/sqrt(var + eps) exactly 1 in fp32,
// so a folded BatchNorm only adds its bias (batch_norm_eval_ and at::batch_norm add eps in the
// tensor's dtype).
float unit_variance(double eps) {
  const float e = static_cast<float>(eps);
  float v = 1.0f - e;
  for (int i = 0; i < 8 && v + e != 1.0f; ++i) v = std::nextafter(v, v + e < 1.0f ? 2.0f : 0.0f);
  return v;
}

// y = BN(layer(x)) with layer weight `w` (output channels along `out_dim`) and optional bias `b`.
template <typename BN>
void fold_one_batch_norm(at::Tensor& w, int64_t out_dim, at::Tensor b, BN& bn) {
  TORCH_CHECK(bn.running_mean.defined() && bn.running_var.defined() && bn.bias.defined(),
              "fold_batch_norms: a BatchNorm without running statistics or bias (affine = false) cannot be "
              "folded");
  torch::NoGradGuard no_grad;
  const int64_t c = bn.running_mean.numel();
  TORCH_CHECK(w.size(out_dim) == c, "fold_batch_norms: the layer has ", w.size(out_dim),
              " output channels, its BatchNorm ", c);
  const at::Tensor var = bn.running_var.to(at::kDouble), mean = bn.running_mean.to(at::kDouble);
  at::Tensor alpha = (var + bn.options.eps()).rsqrt();
  if (bn.weight.defined()) alpha = alpha * bn.weight.to(at::kDouble);
  at::Tensor beta = -mean * alpha;
  if (bn.bias.defined()) beta = beta + bn.bias.to(at::kDouble);
  std::vector<int64_t> shape(static_cast<size_t>(w.dim()), 1);
  shape[static_cast<size_t>(out_dim < 0 ? w.dim() + out_dim : out_dim)] = c;
  w.copy_(w.to(at::kDouble) * alpha.view(shape));
  if (b.defined()) {
    beta = beta + b.to(at::kDouble) * alpha;
    b.zero_();
  }
  if (bn.weight.defined()) bn.weight.fill_(1.0);
  bn.bias.copy_(beta);
  bn.running_mean.zero_();
  bn.running_var.fill_(unit_variance(bn.options.eps()));
}

void cast_parameter_bf16(at::Tensor& p) {
  if (p.defined()) p.set_data(p.detach().to(at::kBFloat16));
}

template <typename Conv>
void cast_conv_bf16(Conv& m) {
  cast_parameter_bf16(m.weight);
  cast_parameter_bf16(m.bias);
}

}  // namespace

Precision parse_precision(const std::string& name, const std::string& what) {
  if (name == "fp32") return Precision::kFloat32;
  if (name == "bf16") return Precision::kBFloat16;
  throw std::invalid_argument(what + ": unknown precision \"" + name + "\"; allowed values: fp32, bf16");
}

const char* precision_name(Precision p) { return p == Precision::kBFloat16 ? "bf16" : "fp32"; }

std::string bf16_unavailable_reason() {
  if (!ops::cpu_has_bf16())
    return "bf16 inference needs a CPU with AVX512_BF16 (vdpbf16ps; e.g. Intel Cooper Lake / Sapphire Rapids or "
           "later, AMD Zen 4 or later) and this CPU does not report it; without it the bf16 sparse convolution "
           "would run a scalar loop many times slower than fp32. Run with --precision fp32 (the default).";
  const std::string isa = ops::cpu::tile_fma_isa();  // throws on an invalid LIMOE_ISA, naming it
  if (std::string(ops::cpu::tile_dot_bf16_isa()) != "avx512bf16") {
    const char* env = std::getenv("LIMOE_ISA");
    return "bf16 inference needs the avx512 kernels, but the tile ISA in use is " + isa +
           (env && *env ? " (forced by LIMOE_ISA=" + std::string(env) + ")" : std::string(" (forced in code)")) +
           ", with which the bf16 sparse convolution falls back to a scalar loop many times slower than fp32. "
           "Unset LIMOE_ISA (or set it to avx512), or run with --precision fp32.";
  }
  return "";
}

void require_bf16(const std::string& who) {
  const std::string why = bf16_unavailable_reason();
  if (!why.empty()) throw std::runtime_error(who + ": " + why);
}

int64_t fold_batch_norms(torch::nn::Module& net) {
  if (net.is_training())
    throw std::runtime_error("fold_batch_norms: the net is in training mode; folding replaces the BatchNorm "
                             "statistics and is for inference only (call eval() first)");
  torch::NoGradGuard no_grad;
  int64_t folded = 0;
  for (const auto& m : net.modules(/*include_self=*/true)) {
    if (auto* b = dynamic_cast<SparseConvBlockImpl*>(m.get())) {
      fold_one_batch_norm(b->conv->weight, -1, at::Tensor(), *b->norm->bn);
      ++folded;
    } else if (auto* bb = dynamic_cast<SparseBasicBlockImpl*>(m.get())) {
      fold_one_batch_norm(bb->conv1->weight, -1, at::Tensor(), *bb->bn1->bn);
      fold_one_batch_norm(bb->conv2->weight, -1, at::Tensor(), *bb->bn2->bn);
      folded += 2;
      if (bb->down_conv) {
        fold_one_batch_norm(bb->down_conv->weight, -1, at::Tensor(), *bb->down_bn->bn);
        ++folded;
      }
    } else if (auto* c = dynamic_cast<ConvBn2dImpl*>(m.get())) {
      fold_one_batch_norm(c->conv->weight, 0, c->conv->bias, *c->bn);
      ++folded;
    } else if (auto* p = dynamic_cast<PointLayerImpl*>(m.get())) {
      if (p->bn) {
        fold_one_batch_norm(p->linear->weight, 0, p->linear->bias, *p->bn);
        ++folded;
      }
    } else if (auto* s = dynamic_cast<torch::nn::SequentialImpl*>(m.get())) {
      for (size_t i = 0; i + 1 < s->size(); ++i) {
        auto* lin = s->ptr(i)->as<torch::nn::Linear>();
        auto* bn = s->ptr(i + 1)->as<torch::nn::BatchNorm1d>();
        if (!lin || !bn) continue;
        fold_one_batch_norm(lin->weight, 0, lin->bias, *bn);
        ++folded;
      }
    }
  }
  return folded;
}

void cast_to_bf16(Backbone& net) {
  torch::NoGradGuard no_grad;
  for (const auto& m : net.modules(/*include_self=*/true)) {
    if (auto* conv = dynamic_cast<SparseConv3dImpl*>(m.get())) cast_parameter_bf16(conv->weight);
    else if (auto* c = dynamic_cast<ConvBn2dImpl*>(m.get())) cast_conv_bf16(*c->conv);
  }
  if (auto* spv = dynamic_cast<SPVCNNImpl*>(&net)) {
    for (const auto& m : spv->point_transforms->modules(false))
      if (auto* lin = m->as<torch::nn::Linear>()) cast_conv_bf16(*lin);
  }
  if (auto* fr = dynamic_cast<FRNetImpl*>(&net)) {
    // The point layers after the frustum encoder (ops::dense_linear rounds their inputs and
    // returns fp32, so the frustum max and the BatchNorm bias add stay fp32; biases stay fp32).
    // The encoder and its compression stay fp32: they read the raw point columns, and rounding
    // those cost 0.05-0.1 points of argmax agreement on the trained demo SMS for ~10 % of the
    // point-layer work (docs/benchmarks.md, BF16).
    std::set<const torch::nn::Module*> encoder;
    for (const auto& m : fr->encoder_mlp->modules(true)) encoder.insert(m.get());
    encoder.insert(fr->compression.get());
    for (const auto& m : fr->modules(false))
      if (auto* p = dynamic_cast<PointLayerImpl*>(m.get()); p && !encoder.count(p)) cast_parameter_bf16(p->linear->weight);
    // Auxiliary heads on the bf16 maps: not part of the point logits, so no accuracy at stake.
    if (fr->frustum_heads)
      for (const auto& m : fr->frustum_heads->modules(false))
        if (auto* conv = m->as<torch::nn::Conv2d>()) cast_conv_bf16(*conv);
  }
}

void apply_precision(Backbone& net, Precision p, const std::string& who) {
  if (p == Precision::kFloat32) return;
  require_bf16(who);
  net.eval();
  fold_batch_norms(net);
  cast_to_bf16(net);
}

}  // namespace limoe::backbones

// Inference precision of the experts (`--precision fp32|bf16`): BatchNorm folded into the layer
// before it, then the heavy layers cast to bfloat16 while heads, gates and views stay fp32.
// Not for: training (bf16 has no autograd in ops/) or the command line (stages/eval/precision.h).
#pragma once

#include <torch/nn/module.h>

#include <string>

#include "backbones/backbone.h"

namespace limoe::backbones {

enum class Precision { kFloat32, kBFloat16 };

// "fp32" | "bf16"; throws std::invalid_argument naming `what` (e.g. "--precision") otherwise.
Precision parse_precision(const std::string& name, const std::string& what);
const char* precision_name(Precision p);

// "" when bf16 inference can run here at full speed; else one paragraph saying why not (no
// AVX512_BF16 on this CPU, or LIMOE_ISA / set_tile_isa forcing a tile ISA below avx512, with
// which the bf16 sparse conv falls back to a scalar loop) and what to do.
std::string bf16_unavailable_reason();
// Throws std::runtime_error("<who>: " + bf16_unavailable_reason()) when that is not "".
void require_bf16(const std::string& who);

// Folds every eval-mode BatchNorm that directly follows a conv or linear layer into that layer:
// W' = W * alpha per output channel, b' = b * alpha, with alpha = gamma / sqrt(var + eps), computed
// in float64; the BatchNorm is left as a pure bias add (gamma 1, mean 0, var 1 - eps, beta' =
// beta - mean * alpha). Covers SparseConvBlock, SparseBasicBlock, ConvBn2d, PointLayer and
// Linear -> BatchNorm1d pairs in Sequential containers (SPVCNN's point MLPs). Inference only: the
// running statistics are gone afterwards. Returns the number of BatchNorms folded. Throws when
// `net` is in training mode.
int64_t fold_batch_norms(torch::nn::Module& net);

// Casts the layers that carry the work to bfloat16 (docs/benchmarks.md "BF16" for the measured
// choice): every sparse conv (MinkUNet-34, SPVCNN: the AVX512_BF16 kernels of
// ops/kernel_map.h), FRNet's 2D convs and frustum heads (oneDNN through LibTorch), FRNet's point
// layers (ops::dense_linear: bf16 products, fp32 result) and SPVCNN's point-MLP Linear layers
// (oneDNN). Kept fp32: BatchNorm parameters (the bias add is computed in fp32 and rounded once),
// the point layers' biases, every classifier head, the views (voxels, range projection,
// coordinates). Each layer casts its input to its weight's dtype, so the outputs of
// BackboneOutput that stages read (point_feats, logits) stay float32.
void cast_to_bf16(Backbone& net);

// fp32: nothing. bf16: require_bf16(who), fold_batch_norms, cast_to_bf16 (net in eval mode).
void apply_precision(Backbone& net, Precision p, const std::string& who);

}  // namespace limoe::backbones

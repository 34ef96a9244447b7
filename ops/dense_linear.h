// limoe::dense_linear: y = [x_1 | x_2 | ...] W^T + b on the tile kernels, for the per-point layers
// of FRNet and SPVCNN in inference. Why an op of our own: OpenBLAS is held to AVX2 here
// (docs/toolchain.md) and reaches 22-100 GFLOP/s on these skinny [points, C] products, the
// AVX-512 tile kernel ~160 per core, and AVX512_BF16 twice that; and the inputs are taken as a
// list of column blocks of any strides, so the concatenation before a fusion layer is never
// materialised. Not for: training (no gradients; the layers use torch::nn::Linear there).
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>

#include <vector>

namespace limoe::ops {

// inputs: one or more [N, K_i] tensors (any strides, same N); weight [O, sum K_i]; bias [O] or
// none. Returns [N, O], contiguous:
// - float32 / float64 weight: the inputs must have its dtype; every output element is one fused
//   multiply-add chain over the columns of the concatenation in ascending order, starting from
//   the bias (0 without), so the result is the same for any split of the columns into inputs,
//   any thread count and any tile ISA (scalar, avx2, avx512), bit for bit.
// - bfloat16 weight: inputs float32 or bfloat16, rounded to bf16 (nearest even); products exact,
//   accumulated in float32 (tile_dot_bf16, ops/cpu/tile_gemm.h); the result is float32 (so the
//   BatchNorm, ReLU and scatter ops after it need no cast). Deterministic for any thread count.
// Inference only: an input or weight that requires grad while grad mode is on is refused.
at::Tensor dense_linear(const std::vector<at::Tensor>& inputs, const at::Tensor& weight,
                        const c10::optional<at::Tensor>& bias);

}  // namespace limoe::ops

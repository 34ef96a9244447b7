// limoe::build_kernel_map and limoe::sparse_conv3d_mapped: the cached-map form of sparse
// convolution that the backbones use (build a map once per scan and level, reuse it), plus the
// typed KernelMap and its reverse for transposed convs. Not for: the one-call convenience form
// (ops/sparse_conv.h) or the hash table (ops/hash/).
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>

#include <array>
#include <cstdint>

namespace limoe::ops {

// Pairs (in_index[p] -> out_index[p]) of a sparse convolution, grouped by kernel offset k
// ascending (offset_counts[k] pairs each, docs/architecture.md §5 offset order); within an offset, pairs are
// sorted by out_index and every output appears at most once.
struct KernelMap {
  at::Tensor out_coords;     // [M_out, 4] int32 (b, x, y, z): coordinates of the output rows
  at::Tensor in_index;       // [P] int32: input row of each pair
  at::Tensor out_index;      // [P] int32: output row of each pair
  at::Tensor offset_counts;  // [K^3] int64: pairs per offset
  // [M_in, 4] int32: the coordinates the map was built on (set by build_kernel_map; reverse()
  // turns them into the out_coords of the transposed map). Undefined for hand-made maps.
  at::Tensor in_coords;

  int64_t num_out() const;
};

// Offset vector of kernel offset k = (i K + j) K + l: ((i, j, l) - (K-1)/2 [K odd]) * dilation.
std::array<int64_t, 3> kernel_offset(int64_t k, int64_t kernel, int64_t dilation);

// coords [M, 4] int32 (b, x, y, z), unique, values within the packed-key range (batch
// [0, 4095], x/y/z [-65536, 65535]); kernel >= 1 (odd or even), stride >= 1, dilation >= 1.
// Output coordinates and pairs (docs/architecture.md §5):
//  - stride 1: out_coords = coords (or the given out_coords); out[o] += in[o + d_k] W[k];
//  - stride s > 1: out_coords = unique(floor(coords / s)) sorted (or given); out[o] += in[s o + d_k];
//  - transposed: out_coords required for s > 1 (the finer level; for s = 1 it defaults to
//    coords); out[f] += in[(f - d_k) / s] over offsets where s divides f - d_k.
// Bit-identical for any thread count.
KernelMap build_kernel_map(const at::Tensor& coords, int64_t kernel, int64_t stride,
                           int64_t dilation, bool transposed,
                           const c10::optional<at::Tensor>& out_coords);

// The map of the transposed conv that undoes `down_map` (a map with stride s): inputs and
// outputs swapped, pairs re-sorted by their new output, same offsets. num_in is the number of
// rows of the finer level (down_map's inputs). out_coords = down_map.in_coords (undefined if
// down_map has none: the caller then sets it), in_coords = down_map.out_coords. For K = 2,
// s = 2 it equals build_kernel_map(coarse, 2, 2, 1, true, fine).
KernelMap reverse(const KernelMap& down_map, int64_t num_in);

// feats [N, Cin] float32|float64|bfloat16; weight [K^3, Cin, Cout] same dtype; in_index/out_index
// [P] int32|int64, offset_counts [K^3] int64 as in KernelMap (pairs of an offset need not be
// sorted; sorted ones take the fast path). Returns [num_out, Cout]: out[o] = sum over pairs
// (i -> o) of offset k of feats[i] W[k]. Differentiable in feats and weight (float32/float64).
// bfloat16 is for inference: no autograd (an error if feats or weight require grad while grad
// mode is on); the products are summed in fp32 over all offsets and pairs (AVX512_BF16
// vdpbf16ps, else a scalar fallback) and the result is returned as bfloat16, rounded once to
// nearest even. Bit-identical for any thread count.
at::Tensor sparse_conv3d_mapped(const at::Tensor& feats, const at::Tensor& weight,
                                const at::Tensor& in_index, const at::Tensor& out_index,
                                const at::Tensor& offset_counts, int64_t num_out);
at::Tensor sparse_conv3d_mapped(const at::Tensor& feats, const at::Tensor& weight,
                                const KernelMap& map);

// Whether this CPU has AVX512_BF16: without it bfloat16 sparse convs run a slow scalar loop, so a
// caller offering `--precision bf16` should refuse it with a clear message when this is false.
bool cpu_has_bf16();

}  // namespace limoe::ops

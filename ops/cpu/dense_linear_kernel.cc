// CPU kernel of limoe::dense_linear: blocks of output rows in parallel, each running the tile
// kernel once per input block of columns (fp32 / fp64: tile_fma straight on the strided inputs;
// bf16: the block's rows gathered and rounded to bf16 first, then one tile_dot_bf16).
#include <ATen/ATen.h>
#include <torch/library.h>

#include <algorithm>
#include <cstring>
#include <vector>

#include "ops/cpu/checks.h"
#include "ops/cpu/kernels.h"
#include "ops/cpu/parallel.h"
#include "ops/cpu/scratch.h"
#include "ops/cpu/tile_gemm.h"

namespace limoe::ops::cpu {
namespace {

constexpr const char* kDenseLinearOp = "limoe::dense_linear";
// Rows per work item: a multiple of every tile height (6, 12), small enough that the block's
// inputs stay in L2 while each column panel of the weight walks over them.
constexpr int64_t kDenseBlockRows = 96;

struct Part {
  const at::Tensor* t;
  int64_t cols, offset;  // columns of the input and where they start in the weight's rows
};

std::vector<Part> check_dense_args(at::TensorList inputs, const at::Tensor& weight,
                                   const c10::optional<at::Tensor>& bias) {
  TORCH_CHECK(!inputs.empty(), kDenseLinearOp, ": inputs must hold at least one tensor");
  TORCH_CHECK(weight.defined() && weight.dim() == 2 && weight.device().is_cpu(), kDenseLinearOp,
              ": weight must be a [O, K] CPU tensor, got ", detail::describe(weight));
  const at::ScalarType wt = weight.scalar_type();
  TORCH_CHECK(wt == at::kFloat || wt == at::kDouble || wt == at::kBFloat16, kDenseLinearOp,
              ": weight must be float32, float64 or bfloat16, got ", detail::describe(weight));
  std::vector<Part> parts;
  int64_t k = 0;
  for (size_t i = 0; i < inputs.size(); ++i) {
    const at::Tensor& x = inputs[i];
    TORCH_CHECK(x.defined() && x.dim() == 2 && x.device().is_cpu(), kDenseLinearOp, ": inputs[", i,
                "] must be a [N, K] CPU tensor, got ", detail::describe(x));
    TORCH_CHECK(x.size(0) == inputs[0].size(0), kDenseLinearOp, ": inputs[", i, "] has ", x.size(0),
                " rows, inputs[0] ", inputs[0].size(0));
    const bool ok = wt == at::kBFloat16 ? (x.scalar_type() == at::kFloat || x.scalar_type() == at::kBFloat16)
                                        : x.scalar_type() == wt;
    TORCH_CHECK(ok, kDenseLinearOp, ": inputs[", i, "] is ", detail::describe(x), " but the weight is ",
                weight.scalar_type(), " (bfloat16 weights take float32 or bfloat16 inputs, others their own dtype)");
    parts.push_back({&x, x.size(1), k});
    k += x.size(1);
  }
  TORCH_CHECK(weight.size(1) == k, kDenseLinearOp, ": weight has ", weight.size(1),
              " columns but the inputs have ", k, " in all");
  if (bias && bias->defined()) {
    TORCH_CHECK(bias->dim() == 1 && bias->size(0) == weight.size(0) && bias->device().is_cpu(),
                kDenseLinearOp, ": bias must be [O = ", weight.size(0), "], got ", detail::describe(*bias));
    TORCH_CHECK(bias->scalar_type() == (wt == at::kDouble ? at::kDouble : at::kFloat) ||
                    bias->scalar_type() == wt,
                kDenseLinearOp, ": bias dtype ", bias->scalar_type(), " does not go with weight dtype ", wt);
  }
  return parts;
}

// out rows [lo, hi) start at the bias (or 0).
template <typename T>
void init_rows(T* out, int64_t lo, int64_t hi, int64_t cols, const T* bias) {
  for (int64_t r = lo; r < hi; ++r) {
    if (bias)
      std::memcpy(out + r * cols, bias, static_cast<size_t>(cols) * sizeof(T));
    else
      std::fill(out + r * cols, out + (r + 1) * cols, T(0));
  }
}

template <typename T>
void dense_linear_full(const std::vector<Part>& parts, const at::Tensor& weight, const T* bias,
                       at::Tensor& out) {
  const int64_t n = out.size(0), o = out.size(1), ktot = weight.size(1);
  const at::Tensor w = weight.contiguous();
  std::vector<int64_t> panel_at(parts.size() + 1, 0);
  for (size_t i = 0; i < parts.size(); ++i)
    panel_at[i + 1] = panel_at[i] + packed_b_size<T>(parts[i].cols, o);
  // B_i(p, j) = W[j, offset_i + p]: the transpose of the weight's column block i.
  T* packed = detail::scratch<T>(detail::ScratchSlot::kPackedWeight, static_cast<size_t>(panel_at.back()));
  for (size_t i = 0; i < parts.size(); ++i)
    pack_b_transposed(w.data_ptr<T>() + parts[i].offset, ktot, parts[i].cols, o, packed + panel_at[i]);
  T* y = out.data_ptr<T>();
  detail::parallel_items((n + kDenseBlockRows - 1) / kDenseBlockRows, [&](int64_t blk) {
    const int64_t lo = blk * kDenseBlockRows, rows = std::min(kDenseBlockRows, n - lo);
    init_rows(y, lo, lo + rows, o, bias);
    const T* a_rows[kDenseBlockRows];
    T* c_rows[kDenseBlockRows];
    for (int64_t r = 0; r < rows; ++r) c_rows[r] = y + (lo + r) * o;
    for (size_t i = 0; i < parts.size(); ++i) {
      if (parts[i].cols == 0) continue;
      const at::Tensor& x = *parts[i].t;
      const T* base = x.data_ptr<T>();
      for (int64_t r = 0; r < rows; ++r) a_rows[r] = base + (lo + r) * x.stride(0);
      tile_fma(rows, a_rows, x.stride(1), packed + panel_at[i], parts[i].cols, c_rows, o);
    }
  });
}

// dst[r * ld + p] = src[r * s0 + p * s1] as float, for r < rows, p < cols. A strided source (a
// transposed [C, N] map: s0 = 1) is walked 16 columns at a time, so its 16 reads streams run
// along rows and each destination row gets one 64-byte write.
template <typename S>
void gather_as_float(const S* src, int64_t s0, int64_t s1, int64_t rows, int64_t cols, float* dst, int64_t ld) {
  if (s1 == 1) {
    for (int64_t r = 0; r < rows; ++r)
      for (int64_t p = 0; p < cols; ++p) dst[r * ld + p] = static_cast<float>(src[r * s0 + p]);
    return;
  }
  constexpr int64_t kStep = 16;
  for (int64_t p0 = 0; p0 < cols; p0 += kStep) {
    const int64_t p1 = std::min(cols, p0 + kStep);
    for (int64_t r = 0; r < rows; ++r)
      for (int64_t p = p0; p < p1; ++p) dst[r * ld + p] = static_cast<float>(src[r * s0 + p * s1]);
  }
}

// Row r of block [lo, lo + rows) of every input, as float, into dst[r * ktot + offset ...].
void gather_block_float(const std::vector<Part>& parts, int64_t lo, int64_t rows, int64_t ktot, float* dst) {
  for (const Part& part : parts) {
    const at::Tensor& x = *part.t;
    const int64_t s0 = x.stride(0), s1 = x.stride(1);
    if (x.scalar_type() == at::kFloat)
      gather_as_float(x.data_ptr<float>() + lo * s0, s0, s1, rows, part.cols, dst + part.offset, ktot);
    else
      gather_as_float(x.data_ptr<c10::BFloat16>() + lo * s0, s0, s1, rows, part.cols, dst + part.offset, ktot);
  }
}

void dense_linear_bf16(const std::vector<Part>& parts, const at::Tensor& weight, const float* bias,
                       at::Tensor& out) {
  const int64_t n = out.size(0), o = out.size(1), ktot = weight.size(1);
  // B(p, j) = W[j, p]: pack_b_bf16 reads B row-major, so transpose the (small) weight first.
  const at::Tensor wt = weight.t().contiguous();
  uint16_t* packed =
      detail::scratch<uint16_t>(detail::ScratchSlot::kPackedWeight, static_cast<size_t>(packed_b_bf16_size(ktot, o)));
  pack_b_bf16(reinterpret_cast<const uint16_t*>(wt.data_ptr<c10::BFloat16>()), o, ktot, o, packed);
  float* y = out.data_ptr<float>();
  detail::parallel_items((n + kDenseBlockRows - 1) / kDenseBlockRows, [&](int64_t blk) {
    const int64_t lo = blk * kDenseBlockRows, rows = std::min(kDenseBlockRows, n - lo);
    init_rows(y, lo, lo + rows, o, bias);
    float* gathered = detail::scratch<float>(detail::ScratchSlot::kDenseRows, rows * ktot);
    uint16_t* rounded = detail::scratch<uint16_t>(detail::ScratchSlot::kDenseRowsBf16, rows * ktot);
    gather_block_float(parts, lo, rows, ktot, gathered);
    round_to_bf16(gathered, rounded, rows * ktot);
    const uint16_t* a_rows[kDenseBlockRows];
    float* c_rows[kDenseBlockRows];
    for (int64_t r = 0; r < rows; ++r) {
      a_rows[r] = rounded + r * ktot;
      c_rows[r] = y + (lo + r) * o;
    }
    tile_dot_bf16(rows, a_rows, packed, ktot, c_rows, o);
  });
}

}  // namespace

at::Tensor dense_linear_cpu(at::TensorList inputs, const at::Tensor& weight, const c10::optional<at::Tensor>& bias) {
  const std::vector<Part> parts = check_dense_args(inputs, weight, bias);
  (void)tile_fma_isa();  // an invalid LIMOE_ISA throws here, outside any parallel region
  const int64_t n = inputs[0].size(0), o = weight.size(0);
  const at::ScalarType wt = weight.scalar_type();
  const at::ScalarType out_type = wt == at::kDouble ? at::kDouble : at::kFloat;
  at::Tensor out = at::empty({n, o}, weight.options().dtype(out_type));
  if (n == 0 || o == 0) return out;
  at::Tensor b = bias && bias->defined() ? bias->to(out_type).contiguous() : at::Tensor();
  if (wt == at::kBFloat16) {
    dense_linear_bf16(parts, weight, b.defined() ? b.data_ptr<float>() : nullptr, out);
  } else if (wt == at::kDouble) {
    dense_linear_full<double>(parts, weight, b.defined() ? b.data_ptr<double>() : nullptr, out);
  } else {
    dense_linear_full<float>(parts, weight, b.defined() ? b.data_ptr<float>() : nullptr, out);
  }
  return out;
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) { m.impl("dense_linear", &dense_linear_cpu); }

}  // namespace limoe::ops::cpu

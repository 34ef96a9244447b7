// CPU kernels of limoe::sparse_conv3d_mapped and its backward: gather -> GEMM -> scatter fused in
// the register-tile kernel of tile_gemm.h. Parallel over blocks of destination rows (outputs for
// the forward, inputs for the feature gradient): every destination element is one FMA chain over
// (offset ascending, pair ascending), so results are bit-identical for any thread count and no
// atomics are needed. Weight gradients go per fixed output superblock into private partials
// that are added in superblock order. No BLAS call runs inside a parallel region (the
// OpenBLAS-vs-OpenMP oversubscription trap of docs/toolchain.md §8). bfloat16 feats and weight take an
// inference-only forward (tile_dot_bf16, fp32 accumulation, bf16 result).
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <atomic>
#include <limits>
#include <numeric>
#include <vector>

#include "ops/cpu/checks.h"
#include "ops/cpu/kernels.h"
#include "ops/cpu/parallel.h"
#include "ops/cpu/scratch.h"
#include "ops/cpu/tile_gemm.h"

namespace limoe::ops::cpu {
namespace {

constexpr const char* kSparseConvOp = "limoe::sparse_conv3d_mapped";
// Pairs per tile_fma call: 4 AVX2 tiles (6 rows) or 2 AVX-512 tiles (12 rows); 36 and 48 were
// no faster with AVX-512.
constexpr int64_t kGroupRows = 24;
constexpr int64_t kBlockBytes = 256 << 10;  // destination block kept in L2 across offsets

// Pairs as int32 lists with offset segments, sorted by the destination within each segment.
struct Pairs {
  const int32_t* src = nullptr;
  const int32_t* dst = nullptr;
  std::vector<int64_t> start;  // [K^3 + 1]
  at::Tensor keep_src, keep_dst;
};

// One pass per offset (in parallel): range-checks in and out against the row counts, narrows
// int64 lists to int32, and notes whether the destinations of the offset ascend.
template <typename I>
void scan_pairs(const I* in, const I* out, const std::vector<int64_t>& start, int64_t num_in,
                int64_t num_out, bool by_out, int32_t* src32, int32_t* dst32,
                std::vector<char>& sorted, std::atomic<int64_t>& first_bad) {
  const int64_t k3 = static_cast<int64_t>(start.size()) - 1;
  detail::parallel_items(k3, [&](int64_t k) {
    bool ascending = true;
    int64_t prev = std::numeric_limits<int64_t>::min();
    for (int64_t p = start[k]; p < start[k + 1]; ++p) {
      const int64_t i = in[p], o = out[p];
      if (i < 0 || i >= num_in || o < 0 || o >= num_out) {
        int64_t cur = first_bad.load();
        while (p < cur && !first_bad.compare_exchange_weak(cur, p)) {
        }
        return;
      }
      const int64_t d = by_out ? o : i;
      ascending = ascending && d >= prev;
      prev = d;
      if (src32) {
        src32[p] = static_cast<int32_t>(by_out ? i : o);
        dst32[p] = static_cast<int32_t>(d);
      }
    }
    sorted[k] = ascending;
  });
}

// Validates the map against the row counts and orders each offset by destination (stable), so
// the blocked kernels below can find a block's pairs by binary search.
Pairs make_pairs(const at::Tensor& in_index, const at::Tensor& out_index,
                 const at::Tensor& offset_counts, int64_t num_in, int64_t num_out, bool by_out) {
  detail::check_index_dtype(in_index, kSparseConvOp, "in_index");
  detail::check_index_dtype(out_index, kSparseConvOp, "out_index");
  TORCH_CHECK(in_index.dim() == 1 && out_index.dim() == 1 &&
                  in_index.numel() == out_index.numel(),
              kSparseConvOp, ": in_index and out_index must be [P] with the same P, got ",
              detail::describe(in_index), " and ", detail::describe(out_index));
  TORCH_CHECK(in_index.scalar_type() == out_index.scalar_type(), kSparseConvOp,
              ": in_index and out_index must have the same dtype, got ",
              detail::describe(in_index), " and ", detail::describe(out_index));
  detail::check_dtype(offset_counts, kSparseConvOp, "offset_counts", at::kLong);
  TORCH_CHECK(offset_counts.dim() == 1, kSparseConvOp, ": offset_counts must be [K^3], got ",
              detail::describe(offset_counts));
  const int64_t p_total = in_index.numel();
  Pairs pr;
  const at::Tensor counts = offset_counts.contiguous();
  const int64_t k3 = counts.numel();
  pr.start.assign(k3 + 1, 0);
  const int64_t* cp = counts.data_ptr<int64_t>();
  for (int64_t k = 0; k < k3; ++k) {
    TORCH_CHECK(cp[k] >= 0, kSparseConvOp, ": offset_counts[", k, "] = ", cp[k], " is negative");
    pr.start[k + 1] = pr.start[k] + cp[k];
  }
  TORCH_CHECK(pr.start[k3] == p_total, kSparseConvOp, ": offset_counts sum to ", pr.start[k3], " but ",
              p_total, " pairs are given");

  const at::Tensor in_c = in_index.contiguous(), out_c = out_index.contiguous();
  const bool narrow = in_c.scalar_type() == at::kLong;
  at::Tensor src, dst;
  if (narrow) {
    src = at::empty({p_total}, at::kInt);
    dst = at::empty({p_total}, at::kInt);
  } else {
    src = by_out ? in_c : out_c;
    dst = by_out ? out_c : in_c;
  }
  std::vector<char> sorted(k3, 1);
  std::atomic<int64_t> first_bad{p_total};
  if (narrow)
    scan_pairs(in_c.data_ptr<int64_t>(), out_c.data_ptr<int64_t>(), pr.start, num_in, num_out,
               by_out, src.data_ptr<int32_t>(), dst.data_ptr<int32_t>(), sorted, first_bad);
  else
    scan_pairs(in_c.data_ptr<int32_t>(), out_c.data_ptr<int32_t>(), pr.start, num_in, num_out,
               by_out, nullptr, nullptr, sorted, first_bad);
  const int64_t bad = first_bad.load();
  if (bad < p_total) {
    const int64_t i = in_c[bad].item<int64_t>(), o = out_c[bad].item<int64_t>();
    TORCH_CHECK(i >= 0 && i < num_in, kSparseConvOp, ": in_index[", bad, "] = ", i,
                " is outside [0, ", num_in, ") (rows of feats)");
    TORCH_CHECK(false, kSparseConvOp, ": out_index[", bad, "] = ", o, " is outside [0, ", num_out,
                ") (num_out)");
  }
  const int32_t* s = src.data_ptr<int32_t>();
  const int32_t* d = dst.data_ptr<int32_t>();
  if (std::find(sorted.begin(), sorted.end(), 0) != sorted.end()) {
    at::Tensor s2 = src.clone(), d2 = dst.clone();
    int32_t* ss = s2.data_ptr<int32_t>();
    int32_t* dd = d2.data_ptr<int32_t>();
    detail::parallel_items(k3, [&](int64_t k) {
      if (sorted[k]) return;
      const int64_t lo = pr.start[k], hi = pr.start[k + 1];
      std::vector<int64_t> order(hi - lo);
      std::iota(order.begin(), order.end(), lo);
      std::stable_sort(order.begin(), order.end(),
                       [&](int64_t x, int64_t y) { return d[x] < d[y]; });
      for (int64_t p = lo; p < hi; ++p) {
        ss[p] = s[order[p - lo]];
        dd[p] = d[order[p - lo]];
      }
    });
    src = s2;
    dst = d2;
  }
  pr.keep_src = src;
  pr.keep_dst = dst;
  pr.src = src.data_ptr<int32_t>();
  pr.dst = dst.data_ptr<int32_t>();
  return pr;
}

// Destination rows per parallel block: a block of `row_bytes`-byte accumulator rows stays in L2 across the
// offsets, and there are enough blocks to balance the threads (the result does not depend on the size).
int64_t destination_block_rows(int64_t dst_rows, int64_t row_bytes) {
  const int64_t block = std::max<int64_t>(16, kBlockBytes / std::max<int64_t>(1, row_bytes));
  return std::min(block, std::max<int64_t>(16, dst_rows / (8 * at::get_num_threads()) + 1));
}

// The pairs of offset k whose destination lies in [lo, hi), in pair order, as groups of at most
// kGroupRows rows for one tile call each: add(row, s, d) puts pair (s -> d) in row `row` of the group,
// run(rows) makes the call, prefetch(s, d) is told the pair one group ahead (its misses overlap with
// this group's arithmetic). A repeated destination (hand-made maps only) starts a new call: C rows
// must not alias inside one tile call.
template <typename Prefetch, typename Add, typename Run>
inline void for_each_pair_group(const Pairs& pr, int64_t k, int32_t lo, int32_t hi, Prefetch&& prefetch, Add&& add,
                                Run&& run) {
  const int32_t* seg_begin = pr.dst + pr.start[k];
  const int32_t* seg_end = pr.dst + pr.start[k + 1];
  if (seg_begin == seg_end) return;
  const int32_t* first = std::lower_bound(seg_begin, seg_end, lo);
  const int32_t* last = std::lower_bound(first, seg_end, hi);
  int64_t rows = 0;
  for (const int32_t* q = first; q < last; ++q) {
    const int64_t p = q - pr.dst;
    if (q + kGroupRows < last) prefetch(pr.src[p + kGroupRows], q[kGroupRows]);
    if (rows == kGroupRows || (rows > 0 && *q == *(q - 1))) {
      run(rows);
      rows = 0;
    }
    add(rows, pr.src[p], *q);
    ++rows;
  }
  if (rows > 0) run(rows);
}

// dst = 0, then dst[d] += src[s] x B_k for every pair (s -> d) of every offset k, with B_k packed (tile_gemm.h)
// at packed + k * panel_size. Blocks of destination rows run in parallel; each block walks the
// offsets in order and finds its pairs by binary search.
template <typename T>
void gather_gemm_scatter(const T* src, int64_t src_cols, T* dst, int64_t dst_rows,
                         int64_t dst_cols, const T* packed, int64_t panel_size, const Pairs& pr) {
  const int64_t k3 = static_cast<int64_t>(pr.start.size()) - 1;
  const int64_t block = destination_block_rows(dst_rows, dst_cols * static_cast<int64_t>(sizeof(T)));
  const int64_t blocks = (dst_rows + block - 1) / block;
  const int64_t src_bytes = src_cols * static_cast<int64_t>(sizeof(T));
  const int64_t dst_bytes = dst_cols * static_cast<int64_t>(sizeof(T));
  detail::parallel_items(blocks, [&](int64_t b) {
    const T* a_rows[kGroupRows];
    T* c_rows[kGroupRows];
    const int32_t lo = static_cast<int32_t>(b * block);
    const int32_t hi = static_cast<int32_t>(std::min(dst_rows, (b + 1) * block));
    // The block's rows start at zero, written by the thread that accumulates into them.
    std::fill(dst + lo * dst_cols, dst + hi * dst_cols, T(0));
    for (int64_t k = 0; k < k3; ++k) {
      const T* panel = packed + k * panel_size;
      for_each_pair_group(
          pr, k, lo, hi,
          [&](int32_t s, int32_t d) {
            const char* sa = reinterpret_cast<const char*>(src + static_cast<int64_t>(s) * src_cols);
            const char* da = reinterpret_cast<const char*>(dst + static_cast<int64_t>(d) * dst_cols);
            for (int64_t off = 0; off < src_bytes; off += 64) __builtin_prefetch(sa + off);
            for (int64_t off = 0; off < dst_bytes; off += 64) __builtin_prefetch(da + off, 1);
          },
          [&](int64_t row, int32_t s, int32_t d) {
            a_rows[row] = src + static_cast<int64_t>(s) * src_cols;
            c_rows[row] = dst + static_cast<int64_t>(d) * dst_cols;
          },
          [&](int64_t rows) { tile_fma(rows, a_rows, 1, panel, src_cols, c_rows, dst_cols); });
    }
  });
}

// The bf16 forward (inference): as gather_gemm_scatter, with bf16 rows, B_k packed in bf16 pairs
// (pack_b_bf16) and tile_dot_bf16. Each block accumulates in fp32 in the thread's scratch (it
// stays in L2 across the offsets) and is rounded to bf16 (nearest even) once, at the end.
void gather_dot_scatter_bf16(const uint16_t* src, int64_t src_cols, c10::BFloat16* dst,
                             int64_t dst_rows, int64_t dst_cols, const uint16_t* packed,
                             int64_t panel_size, const Pairs& pr) {
  const int64_t k3 = static_cast<int64_t>(pr.start.size()) - 1;
  const int64_t block = destination_block_rows(dst_rows, dst_cols * 4);
  const int64_t blocks = (dst_rows + block - 1) / block;
  const int64_t src_bytes = src_cols * 2;
  detail::parallel_items(blocks, [&](int64_t b) {
    const uint16_t* a_rows[kGroupRows];
    float* c_rows[kGroupRows];
    const int32_t lo = static_cast<int32_t>(b * block);
    const int32_t hi = static_cast<int32_t>(std::min(dst_rows, (b + 1) * block));
    float* acc = detail::scratch<float>(detail::ScratchSlot::kBlockAccum, block * dst_cols);
    std::fill(acc, acc + (hi - lo) * dst_cols, 0.0f);
    for (int64_t k = 0; k < k3; ++k) {
      const uint16_t* panel = packed + k * panel_size;
      for_each_pair_group(
          pr, k, lo, hi,
          [&](int32_t s, int32_t) {
            const char* sa = reinterpret_cast<const char*>(src + static_cast<int64_t>(s) * src_cols);
            for (int64_t off = 0; off < src_bytes; off += 64) __builtin_prefetch(sa + off);
          },
          [&](int64_t row, int32_t s, int32_t d) {
            a_rows[row] = src + static_cast<int64_t>(s) * src_cols;
            c_rows[row] = acc + static_cast<int64_t>(d - lo) * dst_cols;
          },
          [&](int64_t rows) { tile_dot_bf16(rows, a_rows, panel, src_cols, c_rows, dst_cols); });
    }
    round_to_bf16(acc, reinterpret_cast<uint16_t*>(dst + static_cast<int64_t>(lo) * dst_cols),
                  (hi - lo) * dst_cols);
  });
}

// Packs W[k] (k < k3, each [rows, cols] row-major) or its transpose for tile_fma.
template <typename T>
const T* pack_weights(const T* w, int64_t k3, int64_t rows, int64_t cols, bool transpose,
                      int64_t& panel_size) {
  const int64_t kdim = transpose ? cols : rows;
  const int64_t ncols = transpose ? rows : cols;
  panel_size = packed_b_size<T>(kdim, ncols);
  T* packed = detail::scratch<T>(detail::ScratchSlot::kPackedWeight, k3 * panel_size);
  // Sequential: a few hundred KiB of copies, cheaper than one more parallel region.
  for (int64_t k = 0; k < k3; ++k) {
    const T* wk = w + k * rows * cols;
    if (transpose)
      pack_b_transposed(wk, cols, kdim, ncols, packed + k * panel_size);
    else
      pack_b(wk, cols, kdim, ncols, packed + k * panel_size);
  }
  return packed;
}

// gw[k] = sum over pairs (i -> o) of offset k of feats[i]^T grad[o], pairs sorted by o within
// each offset. The outputs are cut into S fixed superblocks (S depends on the sizes only, not on
// the thread count); each superblock walks its outputs block by block and, per block, all
// offsets, so a block's gradient rows and their neighbours' feature rows stay in L2 across the
// K^3 offsets instead of being streamed from memory once per offset. Superblock s sums into its
// own partial gW; partials are added in superblock order.
template <typename T>
void weight_grad(const T* feats, int64_t cin, const T* grad, int64_t cout, int64_t num_out,
                 const Pairs& pr, T* gw) {
  const int64_t k3 = static_cast<int64_t>(pr.start.size()) - 1;
  const int64_t wsize = cin * cout;
  const int64_t row_bytes = (cin + cout) * static_cast<int64_t>(sizeof(T));
  // Pairs per kernel call: their rows are read through pointers (never copied) while every
  // register tile of gW[k] walks over them; the rows of the next call are prefetched.
  const int64_t sub = std::clamp<int64_t>((128 << 10) / row_bytes, 64, 256);
  const int64_t block = 512;  // outputs per block (any size gives the same result)
  int64_t supers = std::clamp<int64_t>(num_out / 4096, 1, 16);
  while (supers > 1 && supers * k3 * wsize * static_cast<int64_t>(sizeof(T)) > (32 << 20))
    --supers;
  T* part = supers == 1 ? gw : detail::scratch<T>(detail::ScratchSlot::kGradPartial,
                                                  supers * k3 * wsize);
  detail::parallel_items(supers, [&](int64_t sb) {
    T* mine = part + sb * k3 * wsize;
    std::fill(mine, mine + k3 * wsize, T(0));
    std::vector<const T*> a_ptrs(sub), b_ptrs(sub);
    std::vector<T*> c_rows(cin);
    const int64_t o_begin = sb * num_out / supers, o_end = (sb + 1) * num_out / supers;
    for (int64_t lo = o_begin; lo < o_end; lo += block) {
      const int64_t hi = std::min(o_end, lo + block);
      for (int64_t k = 0; k < k3; ++k) {
        const int32_t* seg_begin = pr.dst + pr.start[k];
        const int32_t* seg_end = pr.dst + pr.start[k + 1];
        const int64_t first =
            std::lower_bound(seg_begin, seg_end, static_cast<int32_t>(lo)) - pr.dst;
        const int64_t last =
            std::lower_bound(pr.dst + first, seg_end, static_cast<int32_t>(hi)) - pr.dst;
        if (first == last) continue;
        T* c = mine + k * wsize;
        for (int64_t i = 0; i < cin; ++i) c_rows[i] = c + i * cout;
        for (int64_t p0 = first; p0 < last; p0 += sub) {
          const int64_t n = std::min(sub, last - p0);
          for (int64_t r = 0; r < n; ++r) {
            a_ptrs[r] = feats + static_cast<int64_t>(pr.src[p0 + r]) * cin;
            b_ptrs[r] = grad + static_cast<int64_t>(pr.dst[p0 + r]) * cout;
          }
          const int64_t next_end = std::min(last, p0 + n + sub);
          for (int64_t q = p0 + n; q < next_end; ++q) {
            const char* fa = reinterpret_cast<const char*>(
                feats + static_cast<int64_t>(pr.src[q]) * cin);
            for (int64_t off = 0; off < cin * static_cast<int64_t>(sizeof(T)); off += 64)
              __builtin_prefetch(fa + off);
          }
          tile_fma_outer(cin, cout, n, a_ptrs.data(), b_ptrs.data(), c_rows.data());
        }
      }
    }
  });
  if (supers == 1) return;
  const int64_t total = k3 * wsize;
  detail::parallel_items((total + 4095) / 4096, [&](int64_t ch) {
    const int64_t e0 = ch * 4096, e1 = std::min(total, e0 + 4096);
    for (int64_t e = e0; e < e1; ++e) {
      T acc = part[e];
      for (int64_t sb = 1; sb < supers; ++sb) acc += part[sb * total + e];
      gw[e] = acc;
    }
  });
}

void check_conv_args(const at::Tensor& feats, const at::Tensor& weight,
                     const at::Tensor& offset_counts, int64_t num_out) {
  detail::check_shape(feats, kSparseConvOp, "feats", {-1, -1});
  const auto dt = feats.scalar_type();
  TORCH_CHECK(dt == at::kFloat || dt == at::kDouble || dt == at::kBFloat16, kSparseConvOp,
              ": feats must be float32 or float64 (or bfloat16, inference only), got ",
              detail::describe(feats));
  detail::check_shape(weight, kSparseConvOp, "weight", {-1, feats.size(1), -1});
  TORCH_CHECK(weight.scalar_type() == feats.scalar_type(), kSparseConvOp, ": weight dtype ",
              weight.scalar_type(), " differs from feats dtype ", feats.scalar_type());
  TORCH_CHECK(offset_counts.defined() && offset_counts.dim() == 1 &&
                  offset_counts.size(0) == weight.size(0),
              kSparseConvOp, ": offset_counts must be [K^3 = weight.size(0) = ", weight.size(0), "], got ",
              detail::describe(offset_counts));
  TORCH_CHECK(num_out >= 0, kSparseConvOp, ": num_out must be >= 0, got ", num_out);
}

}  // namespace

at::Tensor sparse_conv3d_mapped_cpu(const at::Tensor& feats, const at::Tensor& weight,
                                    const at::Tensor& in_index, const at::Tensor& out_index,
                                    const at::Tensor& offset_counts, int64_t num_out) {
  check_conv_args(feats, weight, offset_counts, num_out);
  (void)tile_fma_isa();  // an invalid LIMOE_ISA throws here, outside any parallel region
  const Pairs pr = make_pairs(in_index, out_index, offset_counts, feats.size(0), num_out, true);
  const int64_t cin = feats.size(1), cout = weight.size(2), k3 = weight.size(0);
  if (pr.start[k3] == 0 || cin == 0 || cout == 0) return at::zeros({num_out, cout}, feats.options());
  at::Tensor out = at::empty({num_out, cout}, feats.options());
  const at::Tensor f = feats.contiguous(), w = weight.contiguous();
  if (f.scalar_type() == at::kBFloat16) {
    const int64_t panel = packed_b_bf16_size(cin, cout);
    uint16_t* packed =
        detail::scratch<uint16_t>(detail::ScratchSlot::kPackedWeight, k3 * panel);
    const uint16_t* wp = reinterpret_cast<const uint16_t*>(w.data_ptr<c10::BFloat16>());
    for (int64_t k = 0; k < k3; ++k)
      pack_b_bf16(wp + k * cin * cout, cout, cin, cout, packed + k * panel);
    gather_dot_scatter_bf16(reinterpret_cast<const uint16_t*>(f.data_ptr<c10::BFloat16>()), cin,
                            out.data_ptr<c10::BFloat16>(), num_out, cout, packed, panel, pr);
    return out;
  }
  AT_DISPATCH_FLOATING_TYPES(f.scalar_type(), "sparse_conv3d_mapped", [&] {
    int64_t panel = 0;
    const scalar_t* packed = pack_weights(w.data_ptr<scalar_t>(), k3, cin, cout, false, panel);
    gather_gemm_scatter(f.data_ptr<scalar_t>(), cin, out.data_ptr<scalar_t>(), num_out, cout,
                        packed, panel, pr);
  });
  return out;
}

std::tuple<at::Tensor, at::Tensor> sparse_conv3d_mapped_backward_cpu(
    const at::Tensor& grad_out, const at::Tensor& feats, const at::Tensor& weight,
    const at::Tensor& in_index, const at::Tensor& out_index, const at::Tensor& offset_counts,
    bool need_feats, bool need_weight) {
  const int64_t n = feats.size(0), cin = feats.size(1), cout = weight.size(2);
  const int64_t k3 = weight.size(0), num_out = grad_out.size(0);
  TORCH_CHECK(feats.scalar_type() != at::kBFloat16, kSparseConvOp,
              ": bfloat16 is inference only, there is no backward");
  (void)tile_fma_isa();  // an invalid LIMOE_ISA throws here, outside any parallel region
  TORCH_CHECK(grad_out.dim() == 2 && grad_out.size(1) == cout, kSparseConvOp,
              ": grad_out must be [num_out, Cout], got ", detail::describe(grad_out));
  const at::Tensor g = grad_out.to(feats.scalar_type()).contiguous();
  const at::Tensor f = feats.contiguous(), w = weight.contiguous();
  at::Tensor grad_feats, grad_weight;
  if (need_feats) {
    const Pairs pr = make_pairs(in_index, out_index, offset_counts, n, num_out, false);
    if (pr.start[k3] == 0 || cin == 0 || cout == 0) {
      grad_feats = at::zeros({n, cin}, feats.options());
    } else {
      grad_feats = at::empty({n, cin}, feats.options());
      AT_DISPATCH_FLOATING_TYPES(f.scalar_type(), "sparse_conv3d_grad_feats", [&] {
        int64_t panel = 0;
        const scalar_t* packed =
            pack_weights(w.data_ptr<scalar_t>(), k3, cin, cout, true, panel);
        gather_gemm_scatter(g.data_ptr<scalar_t>(), cout, grad_feats.data_ptr<scalar_t>(), n,
                            cin, packed, panel, pr);
      });
    }
  }
  if (need_weight) {
    grad_weight = at::zeros({k3, cin, cout}, weight.options());
    const Pairs pr = make_pairs(in_index, out_index, offset_counts, n, num_out, true);
    if (pr.start[k3] > 0 && cin > 0 && cout > 0) {
      AT_DISPATCH_FLOATING_TYPES(f.scalar_type(), "sparse_conv3d_grad_weight", [&] {
        weight_grad(f.data_ptr<scalar_t>(), cin, g.data_ptr<scalar_t>(), cout, num_out, pr,
                    grad_weight.data_ptr<scalar_t>());
      });
    }
  }
  return {grad_feats, grad_weight};
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) { m.impl("sparse_conv3d_mapped", &sparse_conv3d_mapped_cpu); }

}  // namespace limoe::ops::cpu

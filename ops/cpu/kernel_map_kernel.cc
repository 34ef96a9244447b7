// CPU kernel of limoe::build_kernel_map: input coordinates go into our open-addressing table;
// every output looks up its K^3 candidate inputs into a neighbour table [num_out, K^3], which is
// then compacted into pairs grouped by offset (ascending output within an offset). Submanifold
// maps of sorted coordinates with odd K look up only half the offsets (see `mirror`).
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <array>
#include <vector>

#include "ops/cpu/checks.h"
#include "ops/cpu/coord_table.h"
#include "ops/cpu/kernels.h"
#include "ops/cpu/parallel.h"
#include "ops/cpu/scratch.h"
#include "ops/hash/coord_hash.h"
#include "ops/hash/sort_keys.h"
#include "ops/kernel_map.h"

namespace limoe::ops::cpu {
namespace {

constexpr const char* kKernelMapOp = "limoe::build_kernel_map";
constexpr int64_t kChunk = 2048;  // outputs per compaction chunk (fixed: thread-independent)

inline int64_t floor_div(int64_t a, int64_t b) {
  int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

inline bool fits3(int64_t x, int64_t y, int64_t z) {
  return hash::coord_fits(x) && hash::coord_fits(y) && hash::coord_fits(z);
}

// The keys of a table in ascending order, on up to two threads. Why not one sort_keys: walking
// the slots and sorting were a serial ~20 % of a strided map and capped its 2-thread speed-up
// near 1.25x. The slots are walked in fixed ranges (counted, then copied to their offsets), the
// two halves are sorted side by side, and the sorted halves merged from both ends at once: the
// front merge writes the smallest n/2 keys, the back merge the rest. The keys are distinct, so
// both merges agree on the split and the result does not depend on the thread count.
std::vector<uint64_t> sorted_keys(const hash::CoordHashTable& table) {
  constexpr int64_t kRanges = 64;
  const int64_t cap = table.capacity(), per = (cap + kRanges - 1) / kRanges;
  std::array<int64_t, kRanges + 1> start{};
  detail::parallel_items(kRanges, [&](int64_t r) {
    int64_t n = 0;
    for (int64_t i = r * per, e = std::min(cap, i + per); i < e; ++i)
      n += table.key_at(i) != hash::kEmptyKey;
    start[r + 1] = n;
  });
  for (int64_t r = 0; r < kRanges; ++r) start[r + 1] += start[r];
  const int64_t n = start[kRanges];
  std::vector<uint64_t> halves(n), keys(n);
  uint64_t* k = halves.data();
  detail::parallel_items(kRanges, [&](int64_t r) {
    int64_t o = start[r];
    for (int64_t i = r * per, e = std::min(cap, i + per); i < e; ++i)
      if (table.key_at(i) != hash::kEmptyKey) k[o++] = table.key_at(i);
  });
  const int64_t half = n / 2;
  detail::parallel_items(2, [&](int64_t h) {
    if (h == 0) hash::sort_keys(k, half);
    else hash::sort_keys(k + half, n - half);
  });
  uint64_t* out = keys.data();
  detail::parallel_items(2, [&](int64_t h) {
    if (h == 0) {  // front: the smallest `half` keys
      int64_t a = 0, b = half;
      for (int64_t o = 0; o < half; ++o)
        out[o] = (b >= n || (a < half && k[a] < k[b])) ? k[a++] : k[b++];
    } else {  // back: the largest n - half keys
      int64_t a = half - 1, b = n - 1;
      for (int64_t o = n - 1; o >= half; --o)
        out[o] = (a < 0 || (b >= half && k[b] > k[a])) ? k[b--] : k[a--];
    }
  });
  return keys;
}

// unique(floor(coords / s)) with the batch kept, sorted by (b, x, y, z). The table `dedup`
// (sized for m keys) is left holding every output key -> its row.
at::Tensor downsample(const int32_t* c, int64_t m, int64_t s, hash::CoordHashTable& dedup) {
  detail::insert_rows_grouped(
      dedup, m,
      [&](int64_t r) {
        const int32_t* q = c + 4 * r;
        return hash::pack(q[0], floor_div(q[1], s), floor_div(q[2], s), floor_div(q[3], s));
      },
      [&](uint64_t key, int64_t) { dedup.insert(key, 0); });
  const std::vector<uint64_t> keys = sorted_keys(dedup);
  const int64_t mo = static_cast<int64_t>(keys.size());
  at::Tensor out = at::empty({mo, 4}, at::kInt);
  int32_t* o = out.data_ptr<int32_t>();
  at::parallel_for(0, mo, 4096, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r) {
      for (int f = 0; f < 4; ++f) o[4 * r + f] = static_cast<int32_t>(hash::unpack(keys[r], f));
      dedup.assign(keys[r], static_cast<int32_t>(r));
    }
  });
  return out;
}

// Strided maps whose windows do not overlap (kernel <= stride, no centring: even kernel or 1,
// dilation 1): each input has at most one pair, with its parent floor(c / s) at offset
// c - s * parent. For ascending inputs, inputs of one offset have ascending parents, so grouping
// the inputs by offset (stably) gives each offset's pairs sorted by output, with one lookup per
// input and no table of the inputs at all.
std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> parent_map(const int32_t* c,
                                                                      int64_t m, int64_t K,
                                                                      int64_t s) {
  hash::CoordHashTable dedup(
      m,
      detail::scratch_bytes(detail::ScratchSlot::kHashOutput, hash::CoordHashTable::storage_bytes(m)),
      false);
  detail::clear_parallel(dedup);
  at::Tensor oc = downsample(c, m, s, dedup);
  const int64_t k3 = K * K * K;
  int32_t* parent = detail::scratch<int32_t>(detail::ScratchSlot::kNeighbours, 2 * m);
  int32_t* offset = parent + m;  // -1: the input falls outside its parent's window
  const int64_t chunks = (m + kChunk - 1) / kChunk;
  std::vector<int64_t> pos(chunks * k3, 0);
  detail::parallel_items(chunks, [&](int64_t ch) {
    const int64_t lo = ch * kChunk, hi = std::min(m, lo + kChunk);
    int64_t* cnt = pos.data() + ch * k3;
    for (int64_t r = lo; r < hi; ++r) {
      const int32_t* q = c + 4 * r;
      const int64_t px = floor_div(q[1], s), py = floor_div(q[2], s), pz = floor_div(q[3], s);
      const int64_t dx = q[1] - s * px, dy = q[2] - s * py, dz = q[3] - s * pz;
      if (dx >= K || dy >= K || dz >= K) {
        offset[r] = -1;
        continue;
      }
      parent[r] = dedup.find(hash::pack(q[0], px, py, pz));
      offset[r] = static_cast<int32_t>((dx * K + dy) * K + dz);
      ++cnt[offset[r]];
    }
  });
  at::Tensor counts = at::zeros({k3}, at::kLong);
  int64_t* cnt_out = counts.data_ptr<int64_t>();
  int64_t total = 0;
  for (int64_t k = 0; k < k3; ++k)
    for (int64_t ch = 0; ch < chunks; ++ch) {
      const int64_t n = pos[ch * k3 + k];
      pos[ch * k3 + k] = total;
      total += n;
      cnt_out[k] += n;
    }
  at::Tensor in_index = at::empty({total}, at::kInt);
  at::Tensor out_index = at::empty({total}, at::kInt);
  int32_t* ii = in_index.data_ptr<int32_t>();
  int32_t* oi = out_index.data_ptr<int32_t>();
  detail::parallel_items(chunks, [&](int64_t ch) {
    const int64_t lo = ch * kChunk, hi = std::min(m, lo + kChunk);
    int64_t* at_k = pos.data() + ch * k3;
    for (int64_t r = lo; r < hi; ++r) {
      if (offset[r] < 0) continue;
      const int64_t p = at_k[offset[r]]++;
      ii[p] = static_cast<int32_t>(r);
      oi[p] = parent[r];
    }
  });
  return {oc, in_index, out_index, counts};
}

struct Geometry {
  int64_t kernel, k3, stride, dilation;
  bool transposed;
  std::vector<std::array<int64_t, 3>> delta;  // offset vector per k
  std::vector<uint64_t> key_delta;            // the same, added to a packed key
  int64_t dmin = 0, dmax = 0;                 // range of any offset component
};

Geometry make_geometry(int64_t kernel, int64_t stride, int64_t dilation, bool transposed) {
  Geometry g{kernel, kernel * kernel * kernel, stride, dilation, transposed, {}, {}, 0, 0};
  g.delta.resize(g.k3);
  g.key_delta.resize(g.k3);
  for (int64_t k = 0; k < g.k3; ++k) {
    g.delta[k] = kernel_offset(k, kernel, dilation);
    // Field-wise addition on a packed key is exact while no field leaves its range.
    const int64_t d = g.delta[k][0] * (int64_t{1} << (2 * hash::kCoordBits)) +
                      g.delta[k][1] * (int64_t{1} << hash::kCoordBits) + g.delta[k][2];
    g.key_delta[k] = static_cast<uint64_t>(d);
    for (int a = 0; a < 3; ++a) {
      g.dmin = std::min(g.dmin, g.delta[k][a]);
      g.dmax = std::max(g.dmax, g.delta[k][a]);
    }
  }
  return g;
}

// Candidate keys of output q for offsets k < kmax, non-transposed: the input at s*q + d_k, or
// kEmptyKey where that position cannot be packed (so it cannot hold a voxel).
inline void keys_forward(const Geometry& g, const int32_t* q, int64_t kmax, uint64_t* keys) {
  const int64_t bx = g.stride * q[1], by = g.stride * q[2], bz = g.stride * q[3];
  if (fits3(bx + g.dmin, by + g.dmin, bz + g.dmin) &&
      fits3(bx + g.dmax, by + g.dmax, bz + g.dmax)) {
    const uint64_t base = hash::pack(q[0], bx, by, bz);
    for (int64_t k = 0; k < kmax; ++k) keys[k] = base + g.key_delta[k];
    return;
  }
  for (int64_t k = 0; k < kmax; ++k) {
    const int64_t x = bx + g.delta[k][0], y = by + g.delta[k][1], z = bz + g.delta[k][2];
    keys[k] = fits3(x, y, z) ? hash::pack(q[0], x, y, z) : hash::kEmptyKey;
  }
}

// Transposed: the input at (f - d_k) / s where s divides f - d_k on every axis, else kEmptyKey.
inline void keys_transposed(const Geometry& g, const int32_t* q, uint64_t* keys) {
  const int64_t K = g.kernel;
  // Per axis, the kernel indices whose offset leaves a multiple of s, and the quotient.
  int64_t idx[3][16], quo[3][16], count[3] = {0, 0, 0};
  const int64_t centre = K % 2 == 1 ? (K - 1) / 2 : 0;
  for (int a = 0; a < 3; ++a)
    for (int64_t i = 0; i < K; ++i) {
      const int64_t diff = q[1 + a] - (i - centre) * g.dilation;
      if (floor_div(diff, g.stride) * g.stride == diff) {
        idx[a][count[a]] = i;
        quo[a][count[a]++] = floor_div(diff, g.stride);
      }
    }
  for (int64_t k = 0; k < g.k3; ++k) keys[k] = hash::kEmptyKey;
  for (int64_t u = 0; u < count[0]; ++u)
    for (int64_t v = 0; v < count[1]; ++v)
      for (int64_t w = 0; w < count[2]; ++w)
        if (fits3(quo[0][u], quo[1][v], quo[2][w]))
          keys[(idx[0][u] * K + idx[1][v]) * K + idx[2][w]] =
              hash::pack(q[0], quo[0][u], quo[1][v], quo[2][w]);
}

constexpr int64_t kLookupGroup = 8;    // outputs whose lookups are prefetched together
constexpr int64_t kLookupChunk = 1024;  // outputs per work item

// Neighbour rows nb[r * cols + k] (k < kmax) for outputs [begin, end): keys of a group of
// outputs are computed and their home slots prefetched before any probe runs.
void lookup_rows(const hash::CoordHashTable& table, const Geometry& g, const int32_t* o,
                 int64_t begin, int64_t end, int64_t kmax, int64_t cols, int32_t* nb) {
  const int64_t k3 = g.k3;
  std::vector<uint64_t> keys(kLookupGroup * k3);
  for (int64_t r0 = begin; r0 < end; r0 += kLookupGroup) {
    const int64_t r1 = std::min(end, r0 + kLookupGroup);
    for (int64_t r = r0; r < r1; ++r) {
      uint64_t* kr = keys.data() + (r - r0) * k3;
      if (g.transposed)
        keys_transposed(g, o + 4 * r, kr);
      else
        keys_forward(g, o + 4 * r, kmax, kr);
      for (int64_t k = 0; k < kmax; ++k)
        if (kr[k] != hash::kEmptyKey) table.prefetch(kr[k]);
    }
    for (int64_t r = r0; r < r1; ++r) {
      const uint64_t* kr = keys.data() + (r - r0) * k3;
      int32_t* row = nb + r * cols;
      for (int64_t k = 0; k < kmax; ++k)
        row[k] = kr[k] == hash::kEmptyKey ? -1 : table.find(kr[k]);
    }
  }
}

}  // namespace

std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> build_kernel_map_cpu(
    const at::Tensor& coords, int64_t kernel, int64_t stride, int64_t dilation, bool transposed,
    const c10::optional<at::Tensor>& out_coords) {
  TORCH_CHECK(kernel >= 1 && kernel <= 15, kKernelMapOp, ": kernel must be in [1, 15], got ", kernel);
  TORCH_CHECK(stride >= 1 && stride <= 65536, kKernelMapOp, ": stride must be in [1, 65536], got ",
              stride);
  TORCH_CHECK(dilation >= 1 && dilation <= 65536, kKernelMapOp,
              ": dilation must be in [1, 65536], got ", dilation);
  const bool ascending = detail::check_coords(coords, kKernelMapOp, "coords");
  const bool given = out_coords.has_value() && out_coords->defined();
  TORCH_CHECK(given || !transposed || stride == 1, kKernelMapOp,
              ": a transposed map with stride ", stride,
              " needs out_coords (the finer coordinates it goes back to)");
  const int64_t m = coords.size(0);
  const int32_t* c = coords.data_ptr<int32_t>();

  at::Tensor oc;
  if (given) {
    detail::check_coords(*out_coords, kKernelMapOp, "out_coords");
    oc = *out_coords;
  } else if (stride > 1 && !transposed) {
    if (ascending && dilation == 1 && kernel <= stride && (kernel % 2 == 0 || kernel == 1))
      return parent_map(c, m, kernel, stride);
    hash::CoordHashTable dedup(
        m,
        detail::scratch_bytes(detail::ScratchSlot::kHashOutput, hash::CoordHashTable::storage_bytes(m)),
        false);
    detail::clear_parallel(dedup);
    oc = downsample(c, m, stride, dedup);
  } else {
    oc = coords;
  }
  const Geometry g = make_geometry(kernel, stride, dilation, transposed);
  const int64_t mo = oc.size(0), k3 = g.k3;
  at::Tensor counts = at::zeros({k3}, at::kLong);
  if (m == 0 || mo == 0)
    return {oc.is_same(coords) || given ? oc.clone() : oc, at::empty({0}, at::kInt),
            at::empty({0}, at::kInt), counts};

  hash::CoordHashTable table(
      m, detail::scratch_bytes(detail::ScratchSlot::kHashInput, hash::CoordHashTable::storage_bytes(m)), false);
  detail::clear_parallel(table);
  detail::fill_coord_table(table, c, m, kKernelMapOp, "coords");

  // Submanifold maps of ascending coordinates with odd K look up only the offsets below the
  // centre: pair (o, k, i) implies (i, K^3-1-k, o), and because translation keeps the
  // (b, x, y, z) order, offset K^3-1-k is offset k with in and out swapped, already sorted.
  const bool mirror = !transposed && stride == 1 && kernel % 2 == 1 && oc.is_same(coords) &&
                      ascending;
  const int64_t centre = (k3 - 1) / 2;
  // The schema promises fresh outputs (TorchScript's alias analysis relies on it).
  if (oc.is_same(coords) || given) oc = oc.clone();
  const int32_t* o = oc.data_ptr<int32_t>();
  const int64_t cols = mirror ? centre + 1 : k3;  // neighbour-table columns
  int32_t* nb = detail::scratch<int32_t>(detail::ScratchSlot::kNeighbours, mo * cols);
  detail::parallel_items((mo + kLookupChunk - 1) / kLookupChunk, [&](int64_t ch) {
    const int64_t begin = ch * kLookupChunk, end = std::min(mo, begin + kLookupChunk);
    lookup_rows(table, g, o, begin, end, mirror ? centre : k3, cols, nb);
    if (mirror)
      for (int64_t r = begin; r < end; ++r) nb[r * cols + centre] = static_cast<int32_t>(r);
  });

  // Compaction: counts per (chunk, offset), then each chunk writes its part of every offset.
  const int64_t chunks = (mo + kChunk - 1) / kChunk;
  std::vector<int64_t> pos(chunks * k3, 0);
  detail::parallel_items(chunks, [&](int64_t ch) {
    int64_t* cnt = pos.data() + ch * k3;
    const int64_t lo = ch * kChunk, hi = std::min(mo, lo + kChunk);
    for (int64_t r = lo; r < hi; ++r)
      for (int64_t k = 0; k < cols; ++k) cnt[k] += nb[r * cols + k] >= 0;
    if (mirror)
      for (int64_t k = 0; k < centre; ++k) cnt[k3 - 1 - k] = cnt[k];
  });
  int64_t* cnt_out = counts.data_ptr<int64_t>();
  int64_t total = 0;
  for (int64_t k = 0; k < k3; ++k) {
    for (int64_t ch = 0; ch < chunks; ++ch) {
      const int64_t n = pos[ch * k3 + k];
      pos[ch * k3 + k] = total;
      total += n;
      cnt_out[k] += n;
    }
  }
  TORCH_CHECK(total < (int64_t{1} << 31), kKernelMapOp, ": ", total,
              " pairs do not fit the int32 index lists");
  at::Tensor in_index = at::empty({total}, at::kInt);
  at::Tensor out_index = at::empty({total}, at::kInt);
  int32_t* ii = in_index.data_ptr<int32_t>();
  int32_t* oi = out_index.data_ptr<int32_t>();
  detail::parallel_items(chunks, [&](int64_t ch) {
    const int64_t lo = ch * kChunk, hi = std::min(mo, lo + kChunk);
    for (int64_t k = 0; k < cols; ++k) {
      int64_t p = pos[ch * k3 + k];
      const bool swap = mirror && k < centre;
      int64_t q = swap ? pos[ch * k3 + (k3 - 1 - k)] : 0;
      for (int64_t r = lo; r < hi; ++r) {
        const int32_t v = nb[r * cols + k];
        if (v < 0) continue;
        ii[p] = v;
        oi[p] = static_cast<int32_t>(r);
        ++p;
        if (swap) {
          ii[q] = static_cast<int32_t>(r);
          oi[q] = v;
          ++q;
        }
      }
    }
  });
  return {oc, in_index, out_index, counts};
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) { m.impl("build_kernel_map", &build_kernel_map_cpu); }

}  // namespace limoe::ops::cpu

// Rows grouped by target (see segments.h).
#include "ops/cpu/segments.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

namespace limoe::ops::detail {
namespace {

// g.offsets[s + 1] holds the count of group s and `kept` their sum: turns the counts into offsets
// and places every row i < n with target[i] >= 0 in its group, in ascending i (a stable counting sort).
template <typename Index>
void place_grouped_rows(RowGroups& g, int64_t kept, int64_t size, int64_t n, const Index* target) {
  for (int64_t s = 0; s < size; ++s) g.offsets[s + 1] += g.offsets[s];
  g.rows.resize(kept);
  std::vector<int64_t> cursor(g.offsets.begin(), g.offsets.end() - 1);
  for (int64_t i = 0; i < n; ++i)
    if (target[i] >= 0) g.rows[cursor[target[i]]++] = i;
}

}  // namespace

RowGroups group_rows(const at::Tensor& index, int64_t size, bool skip_negative, const char* op,
                     const char* name) {
  const at::Tensor idx = index.contiguous();
  const int64_t* t = idx.data_ptr<int64_t>();
  const int64_t n = idx.numel();
  RowGroups g;
  g.offsets.assign(size + 1, 0);
  int64_t kept = 0;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t v = t[i];
    if (v < 0 && skip_negative) continue;
    TORCH_CHECK(v >= 0 && v < size, op, ": ", name, "[", i, "] = ", v, " is outside [",
                skip_negative ? "-inf" : "0", ", ", size, ")");
    ++g.offsets[v + 1];
    ++kept;
  }
  place_grouped_rows(g, kept, size, n, t);
  return g;
}

RowGroups group_entries(const int32_t* target, int64_t count, int64_t size) {
  RowGroups g;
  g.offsets.assign(size + 1, 0);
  int64_t kept = 0;
  for (int64_t i = 0; i < count; ++i)
    if (target[i] >= 0) {
      ++g.offsets[target[i] + 1];
      ++kept;
    }
  place_grouped_rows(g, kept, size, count, target);
  return g;
}

// Sum (or mean) of each group's rows; groups with no row give 0.
at::Tensor grouped_sum(const at::Tensor& src2, const detail::RowGroups& g, int64_t size,
                       bool mean) {
  const int64_t c = src2.size(1);
  at::Tensor out = at::zeros({size, c}, src2.options());
  AT_DISPATCH_FLOATING_TYPES(src2.scalar_type(), "grouped_sum", [&] {
    const scalar_t* s = src2.data_ptr<scalar_t>();
    scalar_t* o = out.data_ptr<scalar_t>();
    at::parallel_for(0, size, 256, [&](int64_t begin, int64_t end) {
      for (int64_t t = begin; t < end; ++t) {
        scalar_t* dst = o + t * c;
        const int64_t lo = g.offsets[t], hi = g.offsets[t + 1];
        for (int64_t k = lo; k < hi; ++k) {
          const scalar_t* row = s + g.rows[k] * c;
          for (int64_t j = 0; j < c; ++j) dst[j] += row[j];
        }
        if (mean && hi > lo) {
          const scalar_t count = static_cast<scalar_t>(hi - lo);
          for (int64_t j = 0; j < c; ++j) dst[j] /= count;
        }
      }
    });
  });
  return out;
}

at::Tensor as_matrix(const at::Tensor& src) {
  return (src.dim() == 1 ? src.unsqueeze(1) : src).contiguous();
}

}  // namespace limoe::ops::detail

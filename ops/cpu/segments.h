// Rows grouped by target (a stable counting sort), so that reductions run in parallel over
// targets while each target still adds its rows in ascending row order: the result is the same
// for any thread count. Not for: the maths of any one reduction.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

namespace limoe::ops::detail {

struct RowGroups {
  std::vector<int64_t> offsets;  // [size + 1]: rows of target t are rows[offsets[t] .. offsets[t+1])
  std::vector<int64_t> rows;     // ascending within each target
};

// index [N] int64 in [0, size); with skip_negative, index < 0 marks rows to leave out. A value
// outside the allowed range raises an error naming op, argument, row and value.
RowGroups group_rows(const at::Tensor& index, int64_t size, bool skip_negative, const char* op,
                     const char* name);

// Same for raw int32 targets of `count` entries (-1 = none), e.g. devoxelize's neighbour lists.
RowGroups group_entries(const int32_t* target, int64_t count, int64_t size);

// Sum (mean: divided by the row count) of each group's rows of src2 [N, C] -> [size, C], rows
// added in ascending order; a group with no row gives 0.
at::Tensor grouped_sum(const at::Tensor& src2, const RowGroups& g, int64_t size, bool mean);

// [N] or [N, C] floating src viewed as a contiguous [N, C] matrix.
at::Tensor as_matrix(const at::Tensor& src);

}  // namespace limoe::ops::detail

// Input validation shared by the CPU kernels: every failed check is a TORCH_CHECK whose message
// names the op, the argument and what was wrong. Not for: the kernels' maths.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>

namespace limoe::ops::detail {

// "[5, 4] Int" for messages.
std::string describe(const at::Tensor& t);

// t is defined, on the CPU, with `dim` dimensions; size(d) == sizes[d] where sizes[d] >= 0.
void check_shape(const at::Tensor& t, const char* op, const char* name,
                 std::initializer_list<int64_t> sizes);
// t has dtype float32 or float64.
void check_floating(const at::Tensor& t, const char* op, const char* name);
// t has exactly this dtype.
void check_dtype(const at::Tensor& t, const char* op, const char* name, at::ScalarType dtype);
// t has int32 or int64 dtype.
void check_index_dtype(const at::Tensor& t, const char* op, const char* name);

// The packed-key limits of ops/hash/coord_hash.h on every row of coords ([M, 4] int32, batch
// first): a value that does not fit is reported with its row and column. Returns whether the
// rows strictly ascend in (b, x, y, z) order (as voxelize and downsampled maps produce them),
// which some kernels exploit.
bool check_coords(const at::Tensor& coords, const char* op, const char* name);

}  // namespace limoe::ops::detail

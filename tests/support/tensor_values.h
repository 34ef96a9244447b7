// Tensors from hand-written values and back, for tests that compare with hand-computed results.
#pragma once

#include <ATen/ATen.h>

#include <cstdint>
#include <vector>

namespace limoe::test {

// The values of t (any integer or floating dtype) as int64, in row-major order.
inline std::vector<int64_t> as_int64_vector(const at::Tensor& t) {
  const at::Tensor c = t.to(at::kLong).contiguous();
  return std::vector<int64_t>(c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel());
}

// A double tensor of the given shape from hand-written values (row-major).
inline at::Tensor dbl(std::vector<double> v, std::vector<int64_t> shape) {
  return at::tensor(v, at::kDouble).reshape(shape);
}

}  // namespace limoe::test

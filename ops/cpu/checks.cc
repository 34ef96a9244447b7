// Input validation shared by the CPU kernels (see checks.h).
#include "ops/cpu/checks.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <algorithm>
#include <atomic>
#include <sstream>

#include "ops/hash/coord_hash.h"

namespace limoe::ops::detail {

std::string describe(const at::Tensor& t) {
  if (!t.defined()) return "an undefined tensor";
  std::ostringstream os;
  os << t.sizes() << " " << t.scalar_type();
  if (!t.device().is_cpu()) os << " on " << t.device();
  return os.str();
}

void check_shape(const at::Tensor& t, const char* op, const char* name,
                 std::initializer_list<int64_t> sizes) {
  TORCH_CHECK(t.defined(), op, ": ", name, " is undefined");
  TORCH_CHECK(t.device().is_cpu(), op, ": ", name, " must be a CPU tensor, got ", describe(t));
  bool ok = t.dim() == static_cast<int64_t>(sizes.size());
  int64_t d = 0;
  for (int64_t s : sizes) {
    if (ok && s >= 0 && t.size(d) != s) ok = false;
    ++d;
  }
  if (!ok) {
    std::ostringstream want;
    want << "[";
    d = 0;
    for (int64_t s : sizes) {
      if (d) want << ", ";
      if (s >= 0)
        want << s;
      else
        want << "*";
      ++d;
    }
    want << "]";
    TORCH_CHECK(false, op, ": ", name, " must have shape ", want.str(), ", got ", describe(t));
  }
}

void check_floating(const at::Tensor& t, const char* op, const char* name) {
  TORCH_CHECK(t.scalar_type() == at::kFloat || t.scalar_type() == at::kDouble, op, ": ", name,
              " must be float32 or float64, got ", describe(t));
}

void check_dtype(const at::Tensor& t, const char* op, const char* name, at::ScalarType dtype) {
  TORCH_CHECK(t.scalar_type() == dtype, op, ": ", name, " must be ", dtype, ", got ",
              describe(t));
}

void check_index_dtype(const at::Tensor& t, const char* op, const char* name) {
  TORCH_CHECK(t.scalar_type() == at::kInt || t.scalar_type() == at::kLong, op, ": ", name,
              " must be int32 or int64, got ", describe(t));
}

bool check_coords(const at::Tensor& coords, const char* op, const char* name) {
  check_shape(coords, op, name, {-1, 4});
  check_dtype(coords, op, name, at::kInt);
  TORCH_CHECK(coords.is_contiguous(), op, ": ", name, " must be contiguous");
  const int32_t* c = coords.data_ptr<int32_t>();
  const int64_t m = coords.size(0);
  // The lowest offending row wins, whatever the thread count, so the message is reproducible.
  std::atomic<int64_t> first_bad{m};
  std::atomic<bool> ascending{true};
  at::parallel_for(0, m, 4096, [&](int64_t begin, int64_t end) {
    bool up = true;
    for (int64_t i = begin; i < end; ++i) {
      const int32_t* r = c + 4 * i;
      if (!hash::batch_fits(r[0]) || !hash::coord_fits(r[1]) || !hash::coord_fits(r[2]) ||
          !hash::coord_fits(r[3])) {
        int64_t cur = first_bad.load();
        while (i < cur && !first_bad.compare_exchange_weak(cur, i)) {
        }
        return;
      }
      if (i > 0 && up) {
        const int32_t* q = r - 4;
        up = std::lexicographical_compare(q, q + 4, r, r + 4);
      }
    }
    if (!up) ascending.store(false, std::memory_order_relaxed);
  });
  const int64_t bad = first_bad.load();
  if (bad < m) {
    const int32_t* r = c + 4 * bad;
    int field = 0;
    if (hash::batch_fits(r[0])) field = !hash::coord_fits(r[1]) ? 1 : !hash::coord_fits(r[2]) ? 2 : 3;
    TORCH_CHECK(false, op, ": ", name, " row ", bad, ": ",
                hash::describe_unpackable(field, r[field]),
                " (coordinates are packed into 64-bit keys: batch 12 bits, x/y/z 17 bits each)");
  }
  return ascending.load();
}

}  // namespace limoe::ops::detail

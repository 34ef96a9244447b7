// Helpers for the ops tests: central-difference gradient checks in double, thread-count
// determinism runs and error-message matching. Not for: references of particular ops (each test
// file writes its own from the maths).
#pragma once

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "ops/cpu/scoped_settings.h"
#include "ops/cpu/tile_gemm.h"
#include "ops/voxelize.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace limoe::test {

// with_threads(n, fn), with_tile_isa(isa, fn): fn under a temporary thread count / tile ISA.
using limoe::ops::cpu::with_threads;
using limoe::ops::cpu::with_tile_isa;

// True when a and b have the same shape, dtype and bytes.
inline bool bit_identical(const at::Tensor& a, const at::Tensor& b) {
  if (a.defined() != b.defined()) return false;
  if (!a.defined()) return true;
  if (a.sizes() != b.sizes() || a.scalar_type() != b.scalar_type()) return false;
  const at::Tensor ca = a.contiguous(), cb = b.contiguous();
  return std::memcmp(ca.data_ptr(), cb.data_ptr(), ca.numel() * ca.element_size()) == 0;
}

// Runs fn, which returns a pair of tensors (an output and its gradient), at 1 and at 2 ATen
// threads and checks each member is bit-identical across the two.
template <typename Fn>
void check_pair_same_at_1_and_2_threads(Fn&& fn) {
  const auto one = with_threads(1, fn);
  const auto two = with_threads(2, fn);
  CHECK(bit_identical(one.first, two.first));
  CHECK(bit_identical(one.second, two.second));
}

// Largest |analytic - numeric| over the entries of inputs[which], relative to max(1, |numeric|),
// for the scalar loss L = sum(f(inputs) * probe) with a fixed random probe: analytic from
// autograd, numeric from central differences with step eps. Inputs must be double.
inline double gradient_error(const std::function<at::Tensor(const std::vector<at::Tensor>&)>& f,
                             std::vector<at::Tensor> inputs, size_t which, double eps = 1e-6) {
  for (auto& t : inputs) t = t.detach().clone();
  inputs[which].requires_grad_(true);
  const at::Tensor out = f(inputs);
  at::Tensor probe = at::randn(out.sizes(), out.options().requires_grad(false));
  const at::Tensor loss = (out * probe).sum();
  loss.backward();
  const at::Tensor analytic = inputs[which].grad().contiguous();
  at::Tensor x = inputs[which].detach().clone();
  std::vector<at::Tensor> probe_inputs = inputs;
  double worst = 0;
  double* xp = x.data_ptr<double>();
  const double* ap = analytic.data_ptr<double>();
  auto eval = [&]() {
    probe_inputs[which] = x;
    return (f(probe_inputs).detach() * probe).sum().item<double>();
  };
  for (int64_t e = 0; e < x.numel(); ++e) {
    const double keep = xp[e];
    xp[e] = keep + eps;
    const double up = eval();
    xp[e] = keep - eps;
    const double down = eval();
    xp[e] = keep;
    const double numeric = (up - down) / (2 * eps);
    worst = std::max(worst, std::abs(ap[e] - numeric) / std::max(1.0, std::abs(numeric)));
  }
  return worst;
}

// Catch matcher: the exception message contains every given fragment.
#define LIMOE_REQUIRE_THROWS_WITH_ALL(expr, ...)                                  \
  do {                                                                            \
    bool limoe_threw = false;                                                     \
    try {                                                                         \
      (void)(expr);                                                               \
    } catch (const std::exception& e) {                                           \
      limoe_threw = true;                                                         \
      const std::string limoe_msg = e.what();                                     \
      for (const char* limoe_frag : {__VA_ARGS__}) {                              \
        INFO("message: " << limoe_msg.substr(0, 400));                            \
        CHECK(limoe_msg.find(limoe_frag) != std::string::npos);                   \
      }                                                                           \
    }                                                                             \
    CHECK(limoe_threw);                                                           \
  } while (0)

// Unique voxel coordinates [M, 4] (batch, x, y, z) of n random points with x, y, z in [-lo, hi)
// and batch in [0, batches): voxelized with unit voxels, so duplicates merge.
inline at::Tensor random_voxel_coords(int64_t n, int64_t batches, int64_t lo, int64_t hi) {
  at::Tensor p = at::randint(-lo, hi, {n, 3}).to(at::kDouble);
  at::Tensor b = at::randint(0, batches, {n}, at::kLong);
  return std::get<0>(limoe::ops::voxelize(p, b, {1, 1, 1}));
}

}  // namespace limoe::test

// CPU kernel of limoe::range_project: docs/architecture.md §4 eq. 1 (docs/upstream.md §1.5), computed in double
// for float and double input, floored and clamped to the image.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <atomic>
#include <cmath>

#include "ops/cpu/checks.h"
#include "ops/cpu/kernels.h"

namespace limoe::ops::cpu {
namespace {

constexpr const char* kRangeProjectOp = "limoe::range_project";

}  // namespace

std::tuple<at::Tensor, at::Tensor, at::Tensor> range_project_cpu(const at::Tensor& points_xyz,
                                                                 int64_t H, int64_t W,
                                                                 double fov_up_deg,
                                                                 double fov_down_deg) {
  detail::check_shape(points_xyz, kRangeProjectOp, "points_xyz", {-1, 3});
  detail::check_floating(points_xyz, kRangeProjectOp, "points_xyz");
  TORCH_CHECK(H >= 1 && W >= 1, kRangeProjectOp, ": H and W must be >= 1, got H = ", H, ", W = ", W);
  TORCH_CHECK(std::isfinite(fov_up_deg) && std::isfinite(fov_down_deg), kRangeProjectOp,
              ": fov_up_deg and fov_down_deg must be finite, got ", fov_up_deg, " and ",
              fov_down_deg);
  // The released code's form: pitch + |fov_down| over |fov_up| + |fov_down| (fov_down given
  // negative, e.g. -25 for SemanticKITTI).
  const double down = std::abs(fov_down_deg) * kPi / 180.0;
  const double fov = (std::abs(fov_up_deg) + std::abs(fov_down_deg)) * kPi / 180.0;
  TORCH_CHECK(fov > 0, kRangeProjectOp, ": |fov_up_deg| + |fov_down_deg| must be > 0");

  const int64_t n = points_xyz.size(0);
  at::Tensor rows = at::empty({n}, at::kLong);
  at::Tensor cols = at::empty({n}, at::kLong);
  at::Tensor depth = at::empty({n}, points_xyz.options());
  if (n == 0) return {rows, cols, depth};
  const at::Tensor pts = points_xyz.contiguous();
  int64_t* r = rows.data_ptr<int64_t>();
  int64_t* c = cols.data_ptr<int64_t>();
  std::atomic<int64_t> first_bad{n};
  AT_DISPATCH_FLOATING_TYPES(pts.scalar_type(), "range_project", [&] {
    const scalar_t* p = pts.data_ptr<scalar_t>();
    scalar_t* d = depth.data_ptr<scalar_t>();
    at::parallel_for(0, n, 4096, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        const double x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
        if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
          int64_t cur = first_bad.load();
          while (i < cur && !first_bad.compare_exchange_weak(cur, i)) {
          }
          return;
        }
        const double dist = std::sqrt(x * x + y * y + z * z);
        // A point at the origin has no direction; pitch 0 puts it on the horizon row.
        const double pitch = dist > 0 ? std::asin(std::clamp(z / dist, -1.0, 1.0)) : 0.0;
        const double u = 0.5 * (1.0 - std::atan2(y, x) / kPi) * static_cast<double>(W);
        const double v = (1.0 - (pitch + down) / fov) * static_cast<double>(H);
        c[i] = std::clamp<int64_t>(static_cast<int64_t>(std::floor(u)), 0, W - 1);
        // floor(v) can be far outside the image (points beyond the FoV): clamp in double first.
        r[i] = static_cast<int64_t>(std::clamp(std::floor(v), 0.0, static_cast<double>(H - 1)));
        d[i] = static_cast<scalar_t>(dist);
      }
    });
    const int64_t bad = first_bad.load();
    TORCH_CHECK(bad == n, kRangeProjectOp, ": points_xyz row ", bad, " is not finite (", p[3 * bad], ", ",
                p[3 * bad + 1], ", ", p[3 * bad + 2], ")");
  });
  return {rows, cols, depth};
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) { m.impl("range_project", &range_project_cpu); }

}  // namespace limoe::ops::cpu

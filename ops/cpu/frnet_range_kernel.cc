// CPU kernels of limoe::frnet_project and limoe::range_interpolate. The trigonometry runs as ATen
// float32 tensor ops in FRNet's order, so the pixels equal those of FRNet's PyTorch code bit for
// bit (a scalar libm loop differs in the last bit for ~20 % of atan2 values, which moves points
// lying on a pixel border). The pixel bookkeeping is a plain serial loop: it is O(N) and cheap.
#include <ATen/ATen.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "ops/cpu/checks.h"
#include "ops/cpu/kernels.h"

namespace limoe::ops::cpu {
namespace {


void check_grid(const char* op, int64_t H, int64_t W, double fov_up_deg, double fov_down_deg) {
  TORCH_CHECK(H >= 1 && W >= 1 && H <= (1 << 16) && W <= (1 << 20), op, ": H and W must be in [1, 65536] and [1, 2^20], got H = ", H,
              ", W = ", W);
  TORCH_CHECK(std::isfinite(fov_up_deg) && std::isfinite(fov_down_deg) && std::abs(fov_up_deg) + std::abs(fov_down_deg) > 0,
              op, ": fov_up_deg and fov_down_deg must be finite and not both 0, got ", fov_up_deg, " and ",
              fov_down_deg);
}

// rows, cols of FRNet's projection: float32 ops in the upstream order (see frnet_range.h).
std::tuple<at::Tensor, at::Tensor> project(const at::Tensor& xyz, int64_t H, int64_t W, double fov_up_deg,
                                           double fov_down_deg, const char* op) {
  const double up = fov_up_deg / 180.0 * kPi, down = fov_down_deg / 180.0 * kPi;
  const double fov = std::abs(down) + std::abs(up);
  const at::Tensor x = xyz.select(1, 0), y = xyz.select(1, 1), z = xyz.select(1, 2);
  const at::Tensor depth = at::linalg_norm(xyz, 2, at::IntArrayRef{1});
  const at::Tensor finite = at::isfinite(xyz).all(1).logical_and(depth > 0);
  if (!finite.all().item<bool>()) {
    const int64_t bad = at::logical_not(finite).nonzero().select(1, 0)[0].item<int64_t>();
    TORCH_CHECK(false, op, ": point ", bad, " is not finite or lies at the origin (", xyz[bad][0].item<float>(), ", ",
                xyz[bad][1].item<float>(), ", ", xyz[bad][2].item<float>(), ")");
  }
  const at::Tensor yaw = at::neg(at::atan2(y, x));
  const at::Tensor pitch = at::arcsin(at::div(z, depth));
  at::Tensor cx = at::mul(at::add(at::div(yaw, kPi), 1.0), 0.5);
  at::Tensor cy = at::rsub(at::div(at::add(pitch, std::abs(down)), fov), 1.0);
  cx = at::mul(cx, static_cast<double>(W));
  cy = at::mul(cy, static_cast<double>(H));
  at::Tensor cols = at::clamp(at::floor(cx), 0.0, static_cast<double>(W - 1)).to(at::kLong);
  at::Tensor rows = at::clamp(at::floor(cy), 0.0, static_cast<double>(H - 1)).to(at::kLong);
  return {rows.contiguous(), cols.contiguous()};
}

}  // namespace

std::tuple<at::Tensor, at::Tensor> frnet_project_cpu(const at::Tensor& points_xyz, int64_t H, int64_t W,
                                                     double fov_up_deg, double fov_down_deg) {
  constexpr const char* kOp = "limoe::frnet_project";
  detail::check_shape(points_xyz, kOp, "points_xyz", {-1, 3});
  TORCH_CHECK(points_xyz.scalar_type() == at::kFloat, kOp, ": points_xyz must be float32 (FRNet's precision), got ",
              points_xyz.scalar_type());
  check_grid(kOp, H, W, fov_up_deg, fov_down_deg);
  if (points_xyz.size(0) == 0) return {at::empty({0}, at::kLong), at::empty({0}, at::kLong)};
  return project(points_xyz.contiguous(), H, W, fov_up_deg, fov_down_deg, kOp);
}

std::tuple<at::Tensor, at::Tensor> range_interpolate_cpu(const at::Tensor& points, const at::Tensor& batch, int64_t H,
                                                         int64_t W, double fov_up_deg, double fov_down_deg) {
  constexpr const char* kOp = "limoe::range_interpolate";
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3 && points.scalar_type() == at::kFloat, kOp,
              ": points must be [N, >=3] float32, got ", points.sizes(), " ", points.scalar_type());
  TORCH_CHECK(batch.dim() == 1 && batch.size(0) == points.size(0) && batch.scalar_type() == at::kLong, kOp,
              ": batch must be [N] int64 with N = ", points.size(0), ", got ", batch.sizes(), " ", batch.scalar_type());
  check_grid(kOp, H, W, fov_up_deg, fov_down_deg);
  const int64_t n = points.size(0), C = points.size(1);
  if (n == 0) return {points.clone(), batch.clone()};
  const at::Tensor pts = points.contiguous();
  const at::Tensor b = batch.contiguous();
  TORCH_CHECK(b.min().item<int64_t>() >= 0, kOp, ": batch values must be >= 0");
  auto [rows_t, cols_t] = project(pts.slice(1, 0, 3), H, W, fov_up_deg, fov_down_deg, kOp);
  const at::Tensor depth = at::linalg_norm(pts.slice(1, 0, 3), 2, at::IntArrayRef{1}).contiguous();
  const int64_t* rows = rows_t.data_ptr<int64_t>();
  const int64_t* cols = cols_t.data_ptr<int64_t>();
  const float* d = depth.data_ptr<float>();
  const int64_t* bi = b.data_ptr<int64_t>();
  const float* p = pts.data_ptr<float>();

  // Points of each scan, in input order.
  const int64_t scans = b.max().item<int64_t>() + 1;
  std::vector<std::vector<int64_t>> members(static_cast<size_t>(scans));
  for (int64_t i = 0; i < n; ++i) members[static_cast<size_t>(bi[i])].push_back(i);

  std::vector<float> added;
  std::vector<int64_t> added_batch;
  std::vector<int64_t> owner(static_cast<size_t>(H * W));
  for (int64_t s = 0; s < scans; ++s) {
    const auto& m = members[static_cast<size_t>(s)];
    if (m.empty()) continue;
    std::fill(owner.begin(), owner.end(), int64_t{-1});
    for (int64_t i : m) {  // nearest wins; equal depth: the lower index (input order)
      int64_t& o = owner[static_cast<size_t>(rows[i] * W + cols[i])];
      if (o < 0 || d[i] < d[o]) o = i;
    }
    const int64_t first = m.front();
    auto valid = [&](int64_t pix) { return owner[static_cast<size_t>(pix)] >= 0 && owner[static_cast<size_t>(pix)] != first; };
    for (int64_t r = 0; r < H; ++r)
      for (int64_t c = 1; c + 1 < W; ++c) {
        const int64_t pix = r * W + c;
        if (valid(pix) || !valid(pix - 1) || !valid(pix + 1)) continue;
        const float* a = p + owner[static_cast<size_t>(pix - 1)] * C;
        const float* z = p + owner[static_cast<size_t>(pix + 1)] * C;
        for (int64_t k = 0; k < C; ++k) added.push_back((a[k] + z[k]) / 2.0f);
        added_batch.push_back(s);
      }
  }
  const int64_t m = static_cast<int64_t>(added_batch.size());
  if (m == 0) return {pts.clone(), b.clone()};
  at::Tensor extra = at::from_blob(added.data(), {m, C}, at::kFloat).clone();
  at::Tensor extra_b = at::from_blob(added_batch.data(), {m}, at::kLong).clone();
  return {at::cat({pts, extra}, 0), at::cat({b, extra_b}, 0)};
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) {
  m.impl("frnet_project", &frnet_project_cpu);
  m.impl("range_interpolate", &range_interpolate_cpu);
}

}  // namespace limoe::ops::cpu

// CPU kernel of limoe::voxelize: floor(p / voxel_size) per point, packed keys, sorted unique
// voxels and the point -> voxel inverse map.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <atomic>
#include <cmath>
#include <sstream>

#include "ops/cpu/checks.h"
#include "ops/cpu/coord_table.h"
#include "ops/cpu/scratch.h"
#include "ops/cpu/kernels.h"
#include "ops/hash/coord_hash.h"
#include "ops/hash/sort_keys.h"

namespace limoe::ops::cpu {
namespace {

constexpr const char* kVoxelizeOp = "limoe::voxelize";

// Why row i cannot be voxelized, or "" if it can.
template <typename T>
std::string voxel_problem(const T* p, int64_t b, const double* size) {
  static const char* const kAxis[] = {"x", "y", "z"};
  if (!hash::batch_fits(b)) return "batch: " + hash::describe_unpackable(0, b);
  for (int d = 0; d < 3; ++d) {
    const double v = static_cast<double>(p[d]);
    if (!std::isfinite(v)) {
      std::ostringstream os;
      os << "points_xyz: " << kAxis[d] << " = " << v << " is not finite";
      return os.str();
    }
    const double q = std::floor(v / size[d]);
    if (!(q >= hash::kCoordMin && q <= hash::kCoordMax)) {
      std::ostringstream os;
      os << "points_xyz: voxel " << kAxis[d] << " = floor(" << v << " / " << size[d]
         << ") = " << q << " is outside [" << hash::kCoordMin << ", " << hash::kCoordMax
         << "] (absurd coordinate, or voxel_size too small)";
      return os.str();
    }
  }
  return "";
}

}  // namespace

std::tuple<at::Tensor, at::Tensor> voxelize_cpu(const at::Tensor& points_xyz,
                                                const at::Tensor& batch,
                                                at::ArrayRef<double> voxel_size) {
  detail::check_shape(points_xyz, kVoxelizeOp, "points_xyz", {-1, 3});
  detail::check_floating(points_xyz, kVoxelizeOp, "points_xyz");
  const int64_t n = points_xyz.size(0);
  detail::check_shape(batch, kVoxelizeOp, "batch", {n});
  detail::check_dtype(batch, kVoxelizeOp, "batch", at::kLong);
  TORCH_CHECK(voxel_size.size() == 3, kVoxelizeOp, ": voxel_size must have 3 entries, got ",
              voxel_size.size());
  double size[3];
  for (int d = 0; d < 3; ++d) {
    size[d] = voxel_size[d];
    TORCH_CHECK(std::isfinite(size[d]) && size[d] > 0, kVoxelizeOp, ": voxel_size[", d,
                "] must be finite and > 0, got ", size[d]);
  }
  if (n == 0)
    return {at::empty({0, 4}, at::kInt), at::empty({0}, at::kLong)};

  const at::Tensor pts = points_xyz.contiguous();
  const at::Tensor bt = batch.contiguous();
  const int64_t* b = bt.data_ptr<int64_t>();
  std::vector<uint64_t> keys(n);
  std::atomic<int64_t> first_bad{n};
  AT_DISPATCH_FLOATING_TYPES(pts.scalar_type(), "voxelize", [&] {
    const scalar_t* p = pts.data_ptr<scalar_t>();
    at::parallel_for(0, n, 2048, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        const scalar_t* q = p + 3 * i;
        const double fx = std::floor(static_cast<double>(q[0]) / size[0]);
        const double fy = std::floor(static_cast<double>(q[1]) / size[1]);
        const double fz = std::floor(static_cast<double>(q[2]) / size[2]);
        // Written so that NaN fails every comparison and lands in the error branch.
        const bool ok = hash::batch_fits(b[i]) && fx >= hash::kCoordMin &&
                        fx <= hash::kCoordMax && fy >= hash::kCoordMin &&
                        fy <= hash::kCoordMax && fz >= hash::kCoordMin && fz <= hash::kCoordMax;
        if (!ok) {
          int64_t cur = first_bad.load();
          while (i < cur && !first_bad.compare_exchange_weak(cur, i)) {
          }
          return;
        }
        keys[i] = hash::pack(b[i], static_cast<int64_t>(fx), static_cast<int64_t>(fy),
                             static_cast<int64_t>(fz));
      }
    });
    const int64_t bad = first_bad.load();
    if (bad < n)
      TORCH_CHECK(false, kVoxelizeOp, ": row ", bad, ": ", voxel_problem(p + 3 * bad, b[bad], size));
  });

  std::vector<uint64_t> unique_keys(keys);
  hash::sort_unique_keys(unique_keys);
  const int64_t m = static_cast<int64_t>(unique_keys.size());

  hash::CoordHashTable table(
      m, detail::scratch_bytes(detail::ScratchSlot::kHashInput, hash::CoordHashTable::storage_bytes(m)),
      false);
  detail::clear_parallel(table);
  at::parallel_for(0, m, 4096, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r) table.insert(unique_keys[r], static_cast<int32_t>(r));
  });

  at::Tensor coords = at::empty({m, 4}, at::kInt);
  at::Tensor inverse = at::empty({n}, at::kLong);
  int32_t* c = coords.data_ptr<int32_t>();
  int64_t* inv = inverse.data_ptr<int64_t>();
  at::parallel_for(0, m, 4096, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r)
      for (int f = 0; f < 4; ++f) c[4 * r + f] = static_cast<int32_t>(hash::unpack(unique_keys[r], f));
  });
  at::parallel_for(0, n, 4096, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) inv[i] = table.find(keys[i]);
  });
  return {coords, inverse};
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) { m.impl("voxelize", &voxelize_cpu); }

}  // namespace limoe::ops::cpu

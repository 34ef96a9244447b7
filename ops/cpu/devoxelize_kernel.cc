// CPU kernels of limoe::devoxelize: trilinear interpolation of voxel features at points, over
// the voxels present among the 8 around each point (docs/architecture.md §5), and its backward.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <atomic>
#include <cmath>

#include "ops/cpu/checks.h"
#include "ops/cpu/coord_table.h"
#include "ops/cpu/kernels.h"
#include "ops/cpu/scratch.h"
#include "ops/cpu/segments.h"
#include "ops/hash/coord_hash.h"

namespace limoe::ops::cpu {
namespace {

constexpr const char* kDevoxelizeOp = "limoe::devoxelize";

std::tuple<at::Tensor, at::Tensor> devoxelize_weights(const at::Tensor& voxel_coords,
                                                          const at::Tensor& points,
                                                          const at::Tensor& batch,
                                                          at::ScalarType weight_dtype) {
  detail::check_coords(voxel_coords, kDevoxelizeOp, "voxel_coords");
  detail::check_shape(points, kDevoxelizeOp, "points", {-1, 3});
  detail::check_floating(points, kDevoxelizeOp, "points");
  const int64_t n = points.size(0);
  detail::check_shape(batch, kDevoxelizeOp, "batch", {n});
  detail::check_dtype(batch, kDevoxelizeOp, "batch", at::kLong);
  at::Tensor neighbours = at::empty({n, 8}, at::kInt);
  at::Tensor weights = at::empty({n, 8}, at::TensorOptions().dtype(weight_dtype));
  if (n == 0) return {neighbours, weights};

  const int64_t m = voxel_coords.size(0);
  const at::Tensor bt = batch.contiguous();
  const int64_t* b = bt.data_ptr<int64_t>();
  hash::CoordHashTable table(
      m, detail::scratch_bytes(detail::ScratchSlot::kHashInput, hash::CoordHashTable::storage_bytes(m)), false);
  detail::clear_parallel(table);
  detail::fill_coord_table(table, voxel_coords.data_ptr<int32_t>(), m, kDevoxelizeOp, "voxel_coords");

  const at::Tensor pts = points.contiguous();
  int32_t* nb = neighbours.data_ptr<int32_t>();
  std::atomic<int64_t> first_bad{n};
  AT_DISPATCH_FLOATING_TYPES(pts.scalar_type(), "devoxelize_points", [&] {
    using point_t = scalar_t;
    const point_t* p = pts.data_ptr<point_t>();
    AT_DISPATCH_FLOATING_TYPES(weight_dtype, "devoxelize_weights", [&] {
      scalar_t* w = weights.data_ptr<scalar_t>();
      at::parallel_for(0, n, 1024, [&](int64_t begin, int64_t end) {
        for (int64_t i = begin; i < end; ++i) {
          const double x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
          if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z) ||
              !hash::batch_fits(b[i])) {
            int64_t cur = first_bad.load();
            while (i < cur && !first_bad.compare_exchange_weak(cur, i)) {
            }
            return;
          }
          const double base[3] = {std::floor(x), std::floor(y), std::floor(z)};
          const double frac[3] = {x - base[0], y - base[1], z - base[2]};
          double wt[8];
          int32_t idx[8];
          double total = 0;
          for (int corner = 0; corner < 8; ++corner) {
            const int d[3] = {(corner >> 2) & 1, (corner >> 1) & 1, corner & 1};
            double weight = 1;
            bool fits = true;
            int64_t q[3];
            for (int a = 0; a < 3; ++a) {
              weight *= d[a] ? frac[a] : 1.0 - frac[a];
              const double qa = base[a] + d[a];
              fits = fits && qa >= hash::kCoordMin && qa <= hash::kCoordMax;
              q[a] = fits ? static_cast<int64_t>(qa) : 0;
            }
            // Corners outside the packable range hold no voxel; a zero weight counts as absent.
            idx[corner] = fits && weight > 0 ? table.find(hash::pack(b[i], q[0], q[1], q[2])) : -1;
            wt[corner] = idx[corner] >= 0 ? weight : 0.0;
            total += wt[corner];
          }
          for (int corner = 0; corner < 8; ++corner) {
            nb[8 * i + corner] = total > 0 ? idx[corner] : -1;
            w[8 * i + corner] = static_cast<scalar_t>(total > 0 ? wt[corner] / total : 0.0);
          }
        }
      });
    });
    const int64_t bad = first_bad.load();
    if (bad < n) {
      TORCH_CHECK(hash::batch_fits(b[bad]), kDevoxelizeOp, ": batch row ", bad, ": ",
                  hash::describe_unpackable(0, b[bad]));
      TORCH_CHECK(false, kDevoxelizeOp, ": points row ", bad, " is not finite (", p[3 * bad], ", ",
                  p[3 * bad + 1], ", ", p[3 * bad + 2], ")");
    }
  });
  return {neighbours, weights};
}

at::Tensor devoxelize_apply(const at::Tensor& voxel_feats, const at::Tensor& neighbours,
                                const at::Tensor& weights) {
  const at::Tensor f = voxel_feats.contiguous();
  const int64_t n = neighbours.size(0), c = f.size(1);
  at::Tensor out = at::zeros({n, c}, f.options());
  if (n == 0 || c == 0) return out;
  const int32_t* nb = neighbours.data_ptr<int32_t>();
  AT_DISPATCH_FLOATING_TYPES(f.scalar_type(), "devoxelize_apply", [&] {
    const scalar_t* src = f.data_ptr<scalar_t>();
    const scalar_t* w = weights.data_ptr<scalar_t>();
    scalar_t* o = out.data_ptr<scalar_t>();
    at::parallel_for(0, n, 512, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        scalar_t* dst = o + i * c;
        for (int corner = 0; corner < 8; ++corner) {
          const int32_t v = nb[8 * i + corner];
          if (v < 0) continue;
          const scalar_t wv = w[8 * i + corner];
          const scalar_t* row = src + static_cast<int64_t>(v) * c;
          for (int64_t j = 0; j < c; ++j) dst[j] += wv * row[j];
        }
      }
    });
  });
  return out;
}

}  // namespace

std::tuple<at::Tensor, at::Tensor, at::Tensor> devoxelize_forward_cpu(
    const at::Tensor& voxel_feats, const at::Tensor& voxel_coords, const at::Tensor& points,
    const at::Tensor& batch) {
  detail::check_shape(voxel_feats, kDevoxelizeOp, "voxel_feats", {-1, -1});
  detail::check_floating(voxel_feats, kDevoxelizeOp, "voxel_feats");
  detail::check_coords(voxel_coords, kDevoxelizeOp, "voxel_coords");
  TORCH_CHECK(voxel_coords.size(0) == voxel_feats.size(0), kDevoxelizeOp, ": voxel_feats has ",
              voxel_feats.size(0), " rows but voxel_coords has ", voxel_coords.size(0));
  auto [neighbours, weights] =
      devoxelize_weights(voxel_coords, points, batch, voxel_feats.scalar_type());
  at::Tensor out = devoxelize_apply(voxel_feats, neighbours, weights);
  return {out, neighbours, weights};
}

at::Tensor devoxelize_cpu(const at::Tensor& voxel_feats, const at::Tensor& voxel_coords,
                          const at::Tensor& points, const at::Tensor& batch) {
  return std::get<0>(devoxelize_forward_cpu(voxel_feats, voxel_coords, points, batch));
}

at::Tensor devoxelize_backward_cpu(const at::Tensor& grad_out, const at::Tensor& neighbours,
                                   const at::Tensor& weights, int64_t num_voxels) {
  const at::Tensor g = grad_out.contiguous();
  const int64_t n = neighbours.size(0), c = g.size(1);
  at::Tensor grad = at::zeros({num_voxels, c}, g.options());
  if (n == 0 || c == 0 || num_voxels == 0) return grad;
  const int32_t* nb = neighbours.data_ptr<int32_t>();
  // Entries (point, corner) grouped by voxel, in ascending entry order: each voxel adds its
  // contributions in a fixed order, with no atomics.
  const detail::RowGroups groups = detail::group_entries(nb, 8 * n, num_voxels);
  AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "devoxelize_backward", [&] {
    const scalar_t* go = g.data_ptr<scalar_t>();
    const scalar_t* w = weights.data_ptr<scalar_t>();
    scalar_t* gv = grad.data_ptr<scalar_t>();
    at::parallel_for(0, num_voxels, 256, [&](int64_t begin, int64_t end) {
      for (int64_t v = begin; v < end; ++v) {
        scalar_t* dst = gv + v * c;
        for (int64_t k = groups.offsets[v]; k < groups.offsets[v + 1]; ++k) {
          const int64_t e = groups.rows[k];
          const scalar_t wv = w[e];
          const scalar_t* row = go + (e / 8) * c;
          for (int64_t j = 0; j < c; ++j) dst[j] += wv * row[j];
        }
      }
    });
  });
  return grad;
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) { m.impl("devoxelize", &devoxelize_cpu); }

}  // namespace limoe::ops::cpu

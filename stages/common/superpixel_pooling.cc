// pool_superpixels(): two segment means and a mask of superpixels that own a pair.
#include "stages/common/superpixel_pooling.h"

#include <ATen/ATen.h>

#include <stdexcept>
#include <string>

#include "ops/segment_mean.h"

namespace limoe::stages {

GlobalSuperpixels global_superpixel_offsets(const std::vector<int64_t>& counts) {
  GlobalSuperpixels g;
  g.offsets.reserve(counts.size() + 1);
  g.offsets.push_back(0);
  for (size_t v = 0; v < counts.size(); ++v) {
    if (counts[v] < 0) throw std::invalid_argument("global_superpixel_offsets: view " + std::to_string(v) + " has a negative count");
    g.offsets.push_back(g.offsets.back() + counts[v]);
  }
  return g;
}

namespace {

void check_pairs(const at::Tensor& feats_3d, const at::Tensor& pair_rows, const at::Tensor& pair_ids, int64_t total) {
  TORCH_CHECK(feats_3d.dim() == 2, "pool_superpixels: feats_3d must be [R, D], got ", feats_3d.sizes());
  TORCH_CHECK(pair_rows.dim() == 1 && pair_rows.scalar_type() == at::kLong, "pool_superpixels: pair_rows must be [M] int64");
  TORCH_CHECK(pair_ids.dim() == 1 && pair_ids.scalar_type() == at::kLong && pair_ids.size(0) == pair_rows.size(0),
              "pool_superpixels: pair_ids must be [M] int64 like pair_rows");
  TORCH_CHECK(total >= 0, "pool_superpixels: total must be >= 0");
  if (pair_rows.numel() > 0) {
    TORCH_CHECK(pair_rows.min().item<int64_t>() >= 0 && pair_rows.max().item<int64_t>() < feats_3d.size(0),
                "pool_superpixels: pair_rows outside [0, ", feats_3d.size(0), ")");
    TORCH_CHECK(pair_ids.min().item<int64_t>() >= 0 && pair_ids.max().item<int64_t>() < total,
                "pool_superpixels: pair_ids outside [0, ", total, ")");
  }
}

}  // namespace

at::Tensor superpixel_means(const at::Tensor& feats_2d, const at::Tensor& pixel_ids, int64_t total) {
  TORCH_CHECK(feats_2d.dim() == 4, "superpixel_means: feats_2d must be [V, D, h, w], got ", feats_2d.sizes());
  TORCH_CHECK(pixel_ids.dim() == 3 && pixel_ids.scalar_type() == at::kLong && pixel_ids.size(0) == feats_2d.size(0) &&
                  pixel_ids.size(1) == feats_2d.size(2) && pixel_ids.size(2) == feats_2d.size(3),
              "superpixel_means: pixel_ids must be [V, h, w] int64 matching feats_2d ", feats_2d.sizes(), ", got ",
              pixel_ids.sizes());
  if (pixel_ids.numel() > 0)
    TORCH_CHECK(pixel_ids.min().item<int64_t>() >= 0 && pixel_ids.max().item<int64_t>() < total,
                "superpixel_means: pixel_ids outside [0, ", total, ")");
  // Every pixel of the superpixel, not only the paired ones.
  const at::Tensor pixels = feats_2d.permute({0, 2, 3, 1}).reshape({-1, feats_2d.size(1)});
  return ops::segment_mean(pixels, pixel_ids.reshape({-1}), total);
}

PooledSuperpixels pool_superpixels(const at::Tensor& feats_3d, const at::Tensor& pair_rows, const at::Tensor& pair_ids,
                                   const at::Tensor& q_all) {
  TORCH_CHECK(q_all.dim() == 2 && feats_3d.dim() == 2 && q_all.size(1) == feats_3d.size(1),
              "pool_superpixels: q_all must be [total, D] with the D of feats_3d, got ", q_all.sizes(), " and ",
              feats_3d.sizes());
  const int64_t total = q_all.size(0);
  check_pairs(feats_3d, pair_rows, pair_ids, total);
  // 3D side: one row per pair (the voxel's embedding repeated for each of its paired points).
  const at::Tensor k_all = ops::segment_mean(feats_3d.index_select(0, pair_rows), pair_ids, total);
  // The released code keeps rows with k[:, 0] != 0; counting pairs is the same test without the
  // (measure-zero) case of a pooled embedding whose first channel is exactly 0.
  const at::Tensor counts = at::bincount(pair_ids, {}, total);
  PooledSuperpixels out;
  out.kept = at::nonzero(counts > 0).reshape({-1});
  out.k = k_all.index_select(0, out.kept);
  out.q = q_all.index_select(0, out.kept);
  out.counts = counts.index_select(0, out.kept);
  return out;
}

PooledSuperpixels pool_superpixels(const at::Tensor& feats_3d, const at::Tensor& pair_rows, const at::Tensor& pair_ids,
                                   const at::Tensor& feats_2d, const at::Tensor& pixel_ids, int64_t total) {
  TORCH_CHECK(feats_2d.dim() == 4 && feats_3d.dim() == 2 && feats_2d.size(1) == feats_3d.size(1),
              "pool_superpixels: feats_2d ", feats_2d.sizes(), " and feats_3d ", feats_3d.sizes(),
              " must have the same channel count");
  check_pairs(feats_3d, pair_rows, pair_ids, total);
  return pool_superpixels(feats_3d, pair_rows, pair_ids, superpixel_means(feats_2d, pixel_ids, total));
}

}  // namespace limoe::stages

// Superpixel / superpoint mean pooling of stage 1 (docs/upstream.md 1.6): pairs and pixels of a batch
// of camera views carry global superpixel ids, the 3D and 2D embeddings are averaged per id, and
// only superpixels with at least one paired point are kept. Not for: the loss (losses/).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

namespace limoe::stages {

// Global ids for a batch of V views: superpixel s of view v becomes offsets[v] + s, where
// offsets are the prefix sums of the views' superpixel counts, so ids are unique per image across
// the whole batch (the released code multiplies the image index by 150 instead; the id space
// differs, the pooled rows and the loss do not).
struct GlobalSuperpixels {
  std::vector<int64_t> offsets;  // V + 1 prefix sums; offsets.back() = total ids
  int64_t total() const { return offsets.empty() ? 0 : offsets.back(); }
};
GlobalSuperpixels global_superpixel_offsets(const std::vector<int64_t>& counts_per_view);

struct PooledSuperpixels {
  at::Tensor k;        // [S, D]: mean 3D embedding of the paired points of each kept superpixel
  at::Tensor q;        // [S, D]: mean 2D embedding of all pixels of each kept superpixel
  at::Tensor kept;     // [S] int64: global ids of the kept superpixels (ascending)
  at::Tensor counts;   // [S] int64: paired points (pairs) behind each kept row of k
};

// The core: k from the 3D rows of the pairs, q_all [total, D] given (the 2D means of every id),
// both restricted to the ids that own at least one pair.
PooledSuperpixels pool_superpixels(const at::Tensor& feats_3d, const at::Tensor& pair_rows, const at::Tensor& pair_ids,
                                   const at::Tensor& q_all);

// The mean of feats_2d [V, D, h, w] over every pixel of each id of pixel_ids [V, h, w]: [total, D].
at::Tensor superpixel_means(const at::Tensor& feats_2d, const at::Tensor& pixel_ids, int64_t total);

// feats_3d [R, D] float: one embedding per 3D row (voxels for voxel nets, points for FRNet).
// pair_rows [M] int64 in [0, R): the 3D row of each (point, pixel) pair; a voxel hit by several
//   paired points counts once per pair, as the released code.
// pair_ids [M] int64 in [0, total): the global superpixel id of each pair's pixel.
// feats_2d [V, D, h, w] float: per-pixel embeddings of the views.
// pixel_ids [V, h, w] int64 in [0, total): global superpixel id of every pixel.
// k and q are not re-normalised. Differentiable in feats_3d and feats_2d. (The trainer uses the
// q_all overload with Head2d::pool, which gives the same q without full-resolution maps.)
PooledSuperpixels pool_superpixels(const at::Tensor& feats_3d, const at::Tensor& pair_rows, const at::Tensor& pair_ids,
                                   const at::Tensor& feats_2d, const at::Tensor& pixel_ids, int64_t total);

}  // namespace limoe::stages

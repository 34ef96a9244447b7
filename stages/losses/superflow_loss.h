// The loss terms of SuperFlow's stage 1 (ECCV 2024; docs/architecture.md §12) on pooled
// superpoint embeddings: the dense-to-sparse consistency of a multi-sweep cloud against its single
// key sweep, the flow-based spatiotemporal contrast across consecutive key frames, and the
// weighted total with the per-frame image-to-LiDAR (spatial) term.
// Not for: pooling (stages/common/superpixel_pooling.h) or making the superpixels view-consistent
// (stages/pretrain/view_consistent_superpixels.h); each term's InfoNCE is contrastive_loss.
#pragma once

#include <ATen/core/Tensor.h>

#include <utility>
#include <vector>

#include "stages/losses/contrastive_loss.h"

namespace limoe::stages::losses {

// Superpoint embeddings of one LiDAR cloud, one row per kept superpixel.
struct Superpoints {
  at::Tensor k;    // [S, D] floating: mean 3D embedding of the superpixel's paired points
  at::Tensor ids;  // [S] int64: the superpixels' global ids, strictly ascending
};

// The rows of a and b that describe the same superpixel (ids present in both), in ascending id
// order: ([T, D], [T, D]). Throws when an ids tensor is not [S] int64 strictly ascending or its
// length differs from k's.
std::pair<at::Tensor, at::Tensor> matched_rows(const Superpoints& a, const Superpoints& b);

// D2S consistency: contrastive_loss(k_sparse, k_dense) over the superpixels both clouds reach,
// the positives being the same superpixel's superpoint from the key sweep and from the dense
// cloud (key sweep + earlier sweeps, paired with the key frame's images), the negatives every
// other matched superpixel. The dense cloud holds the sparse one, so every sparse row matches.
at::Tensor d2s_consistency_loss(const Superpoints& sparse, const Superpoints& dense,
                                double temperature = kDefaultTemperature,
                                ContrastiveForm form = ContrastiveForm::kReleased);

// Flow-based spatiotemporal contrast: for each neighbour frame n (the previous and the next key
// frame), contrastive_loss(k_key, k_n) over the superpixel ids both frames hold, the
// view-consistent (semantic) ids being what ties a superpixel to itself across time; the mean
// over the neighbours. No neighbour gives 0 (connected to key.k).
at::Tensor temporal_contrastive_loss(const Superpoints& key, const std::vector<Superpoints>& neighbours,
                                     double temperature = kDefaultTemperature,
                                     ContrastiveForm form = ContrastiveForm::kReleased);

// The weights of the three terms (the released code adds them with weight 1).
struct SuperflowWeights {
  double spatial = 1.0;
  double d2s = 1.0;
  double temporal = 1.0;
};

struct SuperflowLosses {
  at::Tensor spatial, d2s, temporal, total;
};

// spatial: the image-to-LiDAR contrastive loss of each frame (key, previous, next), averaged;
// total = w.spatial · mean(spatial) + w.d2s · d2s + w.temporal · temporal. Throws for an empty
// `spatial` list or a negative / non-finite weight.
SuperflowLosses superflow_total(const std::vector<at::Tensor>& spatial, const at::Tensor& d2s,
                                const at::Tensor& temporal, const SuperflowWeights& weights);

}  // namespace limoe::stages::losses

// Stage 1 in the SuperFlow paradigm (docs/architecture.md §12): one item = a key frame, its
// neighbouring key frames and a dense multi-sweep cloud, each augmented on its own; the batch that
// holds all of them; and the forward that gives the three loss terms.
// Not for: the SLidR paradigm (pretrain_task.h), the loss formulas (stages/losses/superflow_loss.h).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "stages/common/dataset_config.h"
#include "stages/common/superpixel_cache.h"
#include "stages/losses/superflow_loss.h"
#include "stages/pretrain/pretrain_task.h"

namespace limoe::stages {

struct SuperflowItem {
  PretrainItem key;                       // the key frame: augmented points, one view per camera
  std::vector<PretrainItem> neighbours;   // previous then next key frame (none when the temporal term is off)
  data::Scan dense;                       // key sweep + earlier sweeps in its frame, augmented on its own
  std::vector<geometry::CameraView> dense_pairs;  // per key view: point_index / rows / cols of the dense cloud
  int64_t sweeps_used = 0;                // earlier sweeps in `dense`
  int64_t neighbours_found = 0;           // neighbours that are other frames (at a scene's end the key frame stands in)
};

// Item `index` of `data`: the key frame as make_frame_item; when cfg.superflow.uses_neighbours(),
// the key frames frame_step before and after it in its sequence (the key frame itself where there
// is none, as the released code), each with its own draws; then the dense cloud of
// cfg.superflow.sweeps earlier sweeps (fewer where the dataset has fewer), paired with the key
// frame's views (same flips, same superpixels) before its own point augmentation. Draw order: key,
// previous, next, dense.
SuperflowItem make_superflow_item(const DataSource& data, int64_t index, const PretrainConfig& cfg,
                                  SuperpixelCache& cache, Rng& rng);

// The batch: scans = [key frames | previous | next | dense clouds] (B each; the neighbour blocks
// only with_neighbours). Tensors per key-frame block f ∈ {"", "prev.", "next."}: f + "images",
// "pixel_ids", "pair_points", "pair_ids", "num_superpixels" (as collate_pretrain, pair rows into
// the whole batch); "dense.pair_points", "dense.pair_ids" (the key frame's superpixel ids);
// "sweeps_used", "dense_points", "neighbours_found" (scalars). Class-mask superpixels of scan b
// take the ids [b·S, (b+1)·S) in every view and frame (view_consistent_offsets), SLIC ones a range
// per view.
TrainBatch collate_superflow(std::vector<SuperflowItem> items, SuperpixelSource source, bool with_neighbours);

struct SuperflowForward {
  losses::SuperflowLosses losses;
  int64_t kept = 0;          // kept superpixels of the key frames
  int64_t dense_points = 0;
  int64_t sweeps_used = 0;
};

// One backbone pass over every cloud of the batch, the frozen encoder over every image, pooling
// per frame, then losses::superflow_total of: spatial = image-to-LiDAR contrast of each key-frame
// block, d2s = d2s_consistency_loss(key, dense), temporal = temporal_contrastive_loss(key,
// {prev, next}) (0 without neighbours).
SuperflowForward superflow_forward(PretrainModelImpl& model, const TrainBatch& batch, const PretrainConfig& cfg);

// Log lines for the start of a run: the terms and weights, and what the first (up to 4) scans of
// `data` offer: earlier sweeps found of the `sweeps` asked for and neighbours; a warning when
// none has a sweep (the D2S term then compares the key sweep with itself under another
// augmentation) or, with the temporal term on, none has a neighbour (the key frame stands in).
std::vector<std::string> superflow_data_report(const DataSource& data, const SuperflowConfig& cfg);

}  // namespace limoe::stages

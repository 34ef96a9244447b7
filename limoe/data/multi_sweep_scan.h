// The standard multi-sweep input of the downstream stages (the 10-sweep nuScenes setting): a key
// frame's Scan with up to N earlier sweeps merged into its LiDAR frame (Dataset::sweeps: ego
// motion compensated) and a fifth column, the time lag. Not for: stage 1's dense clouds
// (stages/pretrain/superflow_batch.h) or reading sweeps (the readers).
#pragma once

#include <cstdint>

#include "limoe/data/dataset.h"

namespace limoe::data {

// Point columns of the input with `sweeps` earlier sweeps: 4 (x, y, z, intensity) for a single
// sweep, 5 (+ time lag in seconds) otherwise — the backbone's in_channels must equal it.
inline int64_t multi_sweep_columns(int64_t sweeps) { return sweeps > 0 ? 5 : 4; }

struct SweepScan {
  Scan scan;               // points [M, 5]: the key frame's rows first (time lag 0)
  int64_t key_points = 0;  // rows [0, key_points) are the key frame's
  int64_t sweeps_used = 0;
};

// Scan `row` of `ds` (labels, cameras, pose as ds.get gives them) with up to `sweeps` (>= 1)
// earlier sweeps. Labels: the key frame's, then `ignore_label` for every sweep point (sweep
// points carry no ground truth: the loss skips them and the metric counts the key frame only).
// The ring column is dropped (sweeps have none). Cameras keep their lidar_to_cam: every point is
// in the key frame's LiDAR frame. Throws naming the file when the dataset's merged key frame does
// not have the key scan's point count.
SweepScan with_earlier_sweeps(const Dataset& ds, size_t row, int64_t sweeps, int64_t ignore_label);

}  // namespace limoe::data

// Temporal data: several LiDAR sweeps brought into one frame (ego-motion compensated, with the
// time lag of every point) and the types a dataset uses to offer consecutive frames.
// Not for: reading any layout (the readers fill these) or using them in a stage (stages/pretrain).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

#include "limoe/data/rigid_transform.h"

namespace limoe::data {

// One earlier sweep before it is merged: its points in its own LiDAR frame and the transform that
// takes them into the key frame's LiDAR frame.
struct SweepPart {
  at::Tensor points;        // [N, 4] float32 x, y, z, intensity in the sweep's LiDAR frame
  Mat4 sweep_to_key{};      // 4x4 row-major: p_key = R p_sweep + t
  double time_lag = 0;      // seconds the sweep lies before the key frame (>= 0)
  std::string source;       // file, for messages
};

// A dense cloud: the key frame's points first, then the earlier sweeps', all in the key frame's
// LiDAR frame. `time_lag` is the per-point channel of the standard multi-sweep input (0 for the
// key frame's points, as mmdetection3d's LoadPointsFromMultiSweeps).
struct MultiSweep {
  at::Tensor points;              // [M, 4] float32
  at::Tensor time_lag;            // [M] float32 seconds
  int64_t key_points = 0;         // rows [0, key_points) are the key frame's
  int64_t sweeps_used = 0;        // earlier sweeps merged (may be fewer than asked for)
  std::vector<std::string> sources;  // key frame file, then each sweep's
};

// The transform that takes points of a sweep's LiDAR frame into the key frame's LiDAR frame,
// through the global frame: inv(key_lidar_to_ego) · inv(key_ego_to_global) · sweep_ego_to_global ·
// sweep_lidar_to_ego. With SemanticKITTI-style poses (LiDAR -> world) pass the identity for both
// lidar_to_ego.
Mat4 sweep_to_key_transform(const Mat4& key_lidar_to_ego, const Mat4& key_ego_to_global,
                            const Mat4& sweep_lidar_to_ego, const Mat4& sweep_ego_to_global);

// points [N, 4] float32 -> [N, 4] float32: xyz moved by `transform` (computed in double),
// intensity kept.
at::Tensor transform_points(const at::Tensor& points, const Mat4& transform);

// Merges the key frame's points (time lag 0) and the earlier sweeps (each moved by its
// sweep_to_key). Throws naming the part's source when its points are not [N, 4] float32 or its
// time lag is negative or not finite.
MultiSweep merge_sweeps(const at::Tensor& key_points, const std::string& key_source,
                        const std::vector<SweepPart>& earlier);

}  // namespace limoe::data

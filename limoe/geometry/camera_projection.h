// LiDAR point -> camera pixel pairing through a Camera's intrinsics and lidar_to_cam chain.
// Not for: range-view projection (ops/range_project.h) or image resizing for stage 1.
#pragma once

#include <ATen/core/Tensor.h>

#include "limoe/data/scan.h"

namespace limoe::geometry {

// The points that a camera sees, one row per (point, camera) hit.
struct PixelPairs {
  at::Tensor point_index;  // [M] int64: row of the point in the scan
  at::Tensor u;            // [M] float64: column coordinate (x) in pixels, sub-pixel
  at::Tensor v;            // [M] float64: row coordinate (y) in pixels, sub-pixel
  at::Tensor depth;        // [M] float64: camera z in metres
  int64_t size() const { return point_index.defined() ? point_index.size(0) : 0; }
};

// Projects points [N, >=3] (lidar frame, float32 or float64) into `camera`: p_C = lidar_to_cam·p,
// [u', v', w'] = K·p_C. Keeps points with depth > min_depth and margin < u < W - margin,
// margin < v < H - margin (the nuScenes devkit rule with margin 1, min_depth 1 m).
PixelPairs project_to_camera(const at::Tensor& points, const data::Camera& camera, double min_depth = 1.0,
                             double margin = 1.0);

}  // namespace limoe::geometry

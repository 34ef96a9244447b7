// Beam (ring) ids for KITTI-style scans that store points ring by ring but carry no ring field.
// Not for: nuScenes scans (their ring is column 5 of the .pcd.bin) or range-view projection.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace limoe::data {

// points: [N, >=2] float32: x, y in the LiDAR frame, in sensor order. Returns [N] int64 ring ids.
// Robo3D's rule (docs/formats.md §1.1): u = 0.5·(-atan2(y, -x)/π + 1); a new ring starts at point i
// when u[i-1] > 0.8 and u[i] < 0.2; ring = running count of starts, clipped to num_rings - 1.
at::Tensor recover_rings(const at::Tensor& points, int64_t num_rings = 64);

}  // namespace limoe::data

// Headerless little-endian point and label files: float32 records and uint32/uint8 label arrays.
// Not for: dataset layouts (kitti_reader.h, nuscenes_reader.h) or label mapping (label_map.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>

namespace limoe::data {

// Largest |x|, |y|, |z| (metres, sensor frame) a point file may hold. No automotive LiDAR measures
// beyond a few hundred metres; a larger value is a corrupt or foreign file, and it would reach
// the voxel hash (which packs +-65535 voxels per axis) as a coordinate it cannot hold.
constexpr double kMaxPointCoordinate = 1e4;

// The error for point `point` whose coordinate `axis` (0 x, 1 y, 2 z) is beyond
// kMaxPointCoordinate: "<path>: point 3 has x = 1e+06 in <what>; expected |x|, |y|, |z| <= 10000 m
// (...)". Every point reader (this one, .pcd, .ply, .npy) refuses such a file with it.
std::string far_point_message(const std::string& path, int64_t point, int axis, double value, const std::string& what);

// Reads `floats_per_point` float32 per point. Returns [N, floats_per_point] float32.
// Throws naming the file when it is missing, its size is not a multiple of the record, a value
// is NaN/Inf, or one of the first three fields (x, y, z) has |value| > kMaxPointCoordinate
// (naming the first such point). Such a file is refused whole rather than its bad points
// dropped: predictions (.label), labels and metrics are one per input point, and dropping points
// would shift every later label against its point (docs/reliability.md section 7).
at::Tensor read_float_records(const std::string& path, int64_t floats_per_point, const std::string& what);

// Reads uint32 per point and returns [N] int64 of (value & 0xFFFF), the SemanticKITTI semantic
// id. Throws when the file size is not a multiple of 4 or N != expected_count (when >= 0).
at::Tensor read_semantic_kitti_labels(const std::string& path, int64_t expected_count);

// Reads uint8 per point (nuScenes lidarseg) as [N] int64; N must equal expected_count (>= 0).
at::Tensor read_uint8_labels(const std::string& path, int64_t expected_count);

}  // namespace limoe::data

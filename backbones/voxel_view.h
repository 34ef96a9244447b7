// The sparse-voxel view of a batch (docs/architecture.md section 4): cubic or cylindrical voxels (floored,
// or rounded as mmdetection3d does), per-scan minimum removed, mean (or first-point) features. Not for: the nets that consume it.
#pragma once

#include <ATen/core/Tensor.h>
#include <nlohmann/json_fwd.hpp>

#include <array>
#include <string>

namespace limoe::backbones {

struct VoxelViewOptions {
  std::string type = "cylindrical";            // "cubic": floor(xyz / size); "cylindrical": (rho, phi deg, z)
  std::array<double, 3> size{0.1, 1.0, 0.1};   // metres, or (m, degrees, m) for cylindrical
  std::string feature = "mean";                // "mean" of the voxel's points, or the "first" point
  // "floor": floor(metric / size) (ours); "round": round(metric / float32(size)) computed in
  // float32 with ties to even, mmdetection3d's `voxel_type='minkunet'` rule (docs/interop.md).
  std::string quantize = "floor";
  // Where `size` came from, for errors about the data (from_json sets it).
  std::string json_path = "voxel";

  // Strict reader of {"type", "size", "feature", "quantize"}; errors name `json_path`.
  static VoxelViewOptions from_json(const nlohmann::json& j, const std::string& json_path);
  void validate(const std::string& json_path) const;
};

struct VoxelView {
  at::Tensor coords;     // [M, 4] int32 (b, x, y, z), sorted, each scan's minimum subtracted
  at::Tensor inverse;    // [P] int64: voxel row of each point
  at::Tensor feats;      // [M, C] float32: voxel input features (mean or first of point features)
  at::Tensor positions;  // [P, 3] float32: each point in continuous voxel units, same shift as coords
};

// points [P, C>=3] float32 (x, y, z, features...), batch_index [P] int64, batch_size >= 1.
// Feature columns are the first `in_channels` of `points`. Throws naming `<json_path>.size` when
// the batch spans more voxels per axis than the sparse hash packs (a size too small for the data).
VoxelView compute_voxel_view(const at::Tensor& points, const at::Tensor& batch_index,
                             int64_t batch_size, int64_t in_channels,
                             const VoxelViewOptions& options);

}  // namespace limoe::backbones

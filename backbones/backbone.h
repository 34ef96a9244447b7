// The one interface every 3D backbone (expert) keeps: BackboneInput in, BackboneOutput out.
// Not for: building nets by name (backbones/registry.h) or any particular architecture.
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::data {
struct Batch;
}

namespace limoe::backbones {

// Work counted during one forward pass when BackboneInput::stats is set (benchmarks).
struct ForwardStats {
  int64_t multiply_adds = 0;       // GEMM-like multiply-adds: sparse/dense convs and linear layers
  int64_t kernel_map_pairs = 0;    // (input, output) pairs of every kernel map built
  int64_t kernel_maps_built = 0;   // maps built (cache misses)
  int64_t kernel_maps_reused = 0;  // cache hits (incl. transposed convs mirroring a down conv)
  double kernel_map_seconds = 0;   // wall time spent building kernel maps
};

// A batch of scans as every backbone sees it; each net computes its own view from it.
struct BackboneInput {
  at::Tensor points;       // [P, 4] float32: x, y, z, intensity of all scans, concatenated
  at::Tensor batch_index;  // [P] int64 in [0, batch_size): the scan of each point
  int64_t batch_size = 0;  // <= 0: max(batch_index) + 1
  ForwardStats* stats = nullptr;  // not owned; filled when set

  static BackboneInput from_batch(const limoe::data::Batch& batch);
  // Throws naming the field when shapes or dtypes are wrong; returns the batch size.
  int64_t validate() const;
};

// One output contract for all experts. Fields a net does not produce stay undefined / empty.
struct BackboneOutput {
  at::Tensor point_feats;  // [P, D] float32 in the input's point order (D = feature_dim())
  at::Tensor logits;       // [P, C] float32 when a head is attached (num_classes > 0)

  // Range-view nets (FRNet).
  std::vector<at::Tensor> range_feats;   // each [B, C, H, W]: fused map, then stage maps (full res)
  std::vector<at::Tensor> range_logits;  // each [B, C, H, W]: auxiliary frustum heads
  at::Tensor range_rows;                 // [P] int64: pixel row of each point
  at::Tensor range_cols;                 // [P] int64: pixel column of each point

  // Voxel nets (MinkUNet, SPVCNN).
  at::Tensor voxel_feats;     // [M, D] float32: one row per voxel at stride 1
  at::Tensor voxel_coords;    // [M, 4] int32: (batch, x, y, z), sorted, >= 0 (per-scan minimum removed)
  at::Tensor point_to_voxel;  // [P] int64: voxel row of each point (Voxel2Point = index_select)
  at::Tensor voxel_logits;    // [M, C] when a head is attached
};

// A 3D backbone: a torch::nn::Module with one forward over a batch of scans.
class Backbone : public torch::nn::Module {
 public:
  virtual BackboneOutput forward(const BackboneInput& input) = 0;
  // D of BackboneOutput::point_feats.
  virtual int64_t feature_dim() const = 0;
  // Classes of the attached head (0: no head).
  virtual int64_t num_classes() const = 0;
  // Registry name ("minkunet34", "spvcnn34", "frnet").
  virtual std::string type_name() const = 0;
};

// Number of scalar parameters (trainable or not; buffers excluded), as mmengine counts them.
int64_t count_parameters(const torch::nn::Module& module);

// Channel count scaled by a width multiplier: max(1, round(channels * width)).
int64_t scale_width(int64_t channels, double width);

}  // namespace limoe::backbones

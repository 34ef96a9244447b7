// MinkUNet-34 (docs/architecture.md section 6, docs/upstream.md section 3): the sparse-voxel expert.
// Not for: the point branch (backbones/spvcnn.h) or voxelization details (voxel_view.h).
#pragma once

#include <torch/arg.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>
#include <nlohmann/json_fwd.hpp>

#include <string>
#include <vector>

#include "backbones/backbone.h"
#include "backbones/sparse_modules.h"
#include "backbones/voxel_view.h"

namespace limoe::config {
class ConfigObject;
}

namespace limoe::backbones {

struct MinkUNetOptions {
  TORCH_ARG(int64_t, in_channels) = 4;
  TORCH_ARG(int64_t, stem_channels) = 32;
  TORCH_ARG(std::vector<int64_t>, encoder_channels) = std::vector<int64_t>{32, 64, 128, 256};
  TORCH_ARG(std::vector<int64_t>, decoder_channels) = std::vector<int64_t>{256, 128, 96, 96};
  TORCH_ARG(std::vector<int64_t>, encoder_blocks) = std::vector<int64_t>{2, 3, 4, 6};
  TORCH_ARG(std::vector<int64_t>, decoder_blocks) = std::vector<int64_t>{2, 2, 2, 2};
  TORCH_ARG(double, width) = 1.0;          // multiplies every channel count (tiny nets)
  TORCH_ARG(double, bn_momentum) = 0.05;   // 0.05 pretraining, 0.02 downstream (docs/architecture.md)
  TORCH_ARG(double, bn_eps) = 1e-5;
  TORCH_ARG(int64_t, num_classes) = 0;     // > 0 attaches a Linear head
  TORCH_ARG(VoxelViewOptions, voxel) = VoxelViewOptions{};
 public:

  // Strict: unknown keys throw "<json_path>.<key>: unknown key". Accepts and ignores "type".
  static MinkUNetOptions from_json(const nlohmann::json& j, const std::string& json_path);
  // Reads the MinkUNet keys of `c` (shared with SPVCNN); the caller calls c.finish().
  static MinkUNetOptions read(config::ConfigObject& c);
  void validate() const;  // throws on inconsistent lengths / non-positive values
};

// One decoder level: transposed conv (k2 s2) up, concat [up, skip], BasicBlocks.
class UNetDecoderLevelImpl : public torch::nn::Module {
 public:
  UNetDecoderLevelImpl(int64_t in, int64_t skip, int64_t out, int64_t blocks, const NormOptions& n);
  SparseConvBlock up{nullptr};
  SparseSequential blocks{nullptr};
};
TORCH_MODULE(UNetDecoderLevel);

// The layers MinkUNet and SPVCNN share, registered on their owner as stem / encoder / decoder.
struct UNetLayers {
  SparseSequential stem{nullptr};
  torch::nn::ModuleList encoder{nullptr};
  torch::nn::ModuleList decoder{nullptr};
  std::vector<SparseSequential> encoder_levels;
  std::vector<UNetDecoderLevel> decoder_levels;
  std::vector<int64_t> enc_ch, dec_ch;  // scaled channel counts
  int64_t stem_ch = 0;

  void build(torch::nn::Module& owner, const MinkUNetOptions& o);
  int64_t out_channels() const { return dec_ch.back(); }
};

class MinkUNetImpl : public Backbone {
 public:
  explicit MinkUNetImpl(const MinkUNetOptions& options);
  BackboneOutput forward(const BackboneInput& input) override;
  int64_t feature_dim() const override { return layers_.out_channels(); }
  int64_t num_classes() const override { return options.num_classes(); }
  std::string type_name() const override { return "minkunet34"; }

  // The UNet on an already voxelized input (stride-1 SparseTensor): [M, D] voxel features.
  SparseTensor forward_sparse(const SparseTensor& x);

  MinkUNetOptions options;
  torch::nn::Linear head{nullptr};

 private:
  UNetLayers layers_;
};
TORCH_MODULE(MinkUNet);

}  // namespace limoe::backbones

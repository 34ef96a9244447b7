// The nets CML and SMS mix, as named parts of a config: a backbone (+ the stage-1 3D head for CML
// embeddings), its own optional init_from, and the step that brings its output to the points
// (Range2Point / Voxel2Point / SPVCNN per point). Not for: the MoE layer or any loss.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "backbones/backbone.h"
#include "limoe/config/config.h"
#include "stages/engine/init_from.h"
#include "stages/common/heads.h"

namespace limoe::stages {

// One named net of a mixture: {"backbone": {...registry...}, "init_from": {InitFromConfig} | null}
// plus, for SMS, "loss": "range" | "voxel" | "point" (the view-specific loss it is trained with;
// default: its name when that is one of the three, else by backbone type).
struct PartConfig {
  std::string name;
  nlohmann::json backbone;
  std::optional<InitFromConfig> init_from;
  std::string loss;  // SMS only ("" when the reader was not asked for it)

  // `with_loss`: read (and default) "loss"; CML parts have none.
  static PartConfig read(config::ConfigObject obj, const std::string& name, bool with_loss);
};

// The parts a run uses: "<key>": {"<name>": {PartConfig}, ...} and "<use_key>": ["name", ...]
// (2 or 3 distinct names of that object, in the gates' column order). Parts defined but not
// used are allowed (ablation configs pick subsets of a base config) and never built.
std::vector<PartConfig> read_parts(config::ConfigObject& model, const std::string& key, const std::string& use_key,
                                   bool with_loss, size_t min_parts, size_t max_parts);

// The loss kind of an SMS part: "range" needs range-image logits (FRNet), "voxel" voxel logits.
std::string default_loss_kind(const std::string& name, const nlohmann::json& backbone);

// Loads `cfg` into `module` (a part's submodule: keys are relative to it) and returns the report's
// summary; throws naming `what` and the file.
std::string load_part(torch::nn::Module& module, const InitFromConfig& cfg, const std::string& what);

// Per-point rows of a backbone output: voxel nets give one row per voxel and the point->row map
// (Voxel2Point is index_select), range/point nets one row per point (FRNet's point_feats are its
// Range2Point output already).
struct ExpertRows {
  torch::Tensor feats;       // [R, D]
  torch::Tensor point_rows;  // [P] int64 row of each point; undefined: row i is point i
  torch::Tensor to_points() const { return point_rows.defined() ? feats.index_select(0, point_rows) : feats; }
  // Row of each of `points` ([M] int64 point indices).
  torch::Tensor rows_of(const torch::Tensor& points) const {
    return point_rows.defined() ? point_rows.index_select(0, points) : points;
  }
};

// A backbone followed by the stage-1 3D head (Linear to `dim`, L2-normalised), with the same
// parameter names as stage 1's model ("backbone.", "head_3d."), so a stage-1 checkpoint loads
// with the map {"backbone.": "backbone.", "head_3d.": "head_3d.", "head_2d.": null,
// "image_encoder.": null}. The CML experts and student are EmbeddingNets.
class EmbeddingNetImpl : public torch::nn::Module {
 public:
  EmbeddingNetImpl(const nlohmann::json& backbone, int64_t dim, const std::string& json_path);
  // Embeddings [R, dim] of the rows the backbone produces (voxels or points) and their map.
  ExpertRows forward(const backbones::BackboneInput& input);
  std::shared_ptr<backbones::Backbone> backbone;
  Head3d head_3d{nullptr};
};
TORCH_MODULE(EmbeddingNet);

// The prefixes under a backbone of registry type `type` that hold its class heads (not the
// trunk), when it has them (num_classes > 0): SMS gives them the "other parameters" learning
// rate. MinkUNet / SPVCNN: "head."; FRNet: "decode_head.", "frustum_heads.".
std::vector<std::string> head_prefixes(const std::string& type);

}  // namespace limoe::stages

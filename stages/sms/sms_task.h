// Stage 3 of LiMoE, semantic mixture supervision (SMS), as a Task for the trainer: two or three
// nets (range / voxel / point, from CML students or any checkpoint) with class heads, their logits
// brought to the points and mixed by the MoE layer (noise in training only); loss = CE(fused) +
// each view's own loss; evaluation from the fused logits, with the gates per class.
// Not for: the training loop (trainer.h), the command line (tools/command_mixture.cc) or CML.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "limoe/config/config.h"
#include "limoe/metrics/confusion.h"
#include "stages/common/expert_loading.h"
#include "stages/common/augment.h"
#include "stages/common/expert_net.h"
#include "stages/common/labelled_task.h"
#include "stages/common/moe_layer.h"
#include "stages/common/dataset_config.h"
#include "stages/common/eval_record.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {

// Weights of the loss terms (paper appendix / docs/architecture.md 7: fused CE; range CE + 2 Lovasz +
// Boundary on the range-image logits; voxel CE + 2 Lovasz; point CE).
struct SmsLossWeights {
  double fused_ce = 1.0;
  double range_ce = 1.0, range_lovasz = 2.0, range_boundary = 1.0;
  // CE on FRNet's per-point decode-head logits (the ones the MoE mixes), as FRNet trains that head.
  // 0 gives the literal formula in which only the fused CE reaches them.
  double range_point_ce = 1.0;
  double voxel_ce = 1.0, voxel_lovasz = 2.0;
  double point_ce = 1.0;
};

// How the view terms are computed; the defaults are FRNet's / LiMoE's (docs/upstream.md 1.5, 2.4,
// 2.5), the alternatives this project's earlier choices (docs/config.md "sms").
struct SmsLossForms {
  bool range_heads_sum = true;         // "heads": "sum" over the 4 frustum heads (FRNet) | "mean"
  bool range_ce_over_all = true;       // "ce_average": "all_pixels" (mmdet avg_non_ignore=False) | "labelled"
  bool range_boundary_as_class = true; // "boundary_unlabelled": "as_class" (FRNet) | "masked"
  bool voxel_first_point = true;       // voxel "labels": "first_point" (LiMoE) | "vote"
};

// The stage's keys (the engine reads "train", "optimizer", "scheduler", "init_from"):
// "model": {"nets": {"<name>": {"backbone": {...}, "init_from": {...} | null,
//                               "loss": "range" | "voxel" | "point"}, ...},
//           "use": ["range", "voxel", "point"]  (2 or 3; the gates' column order; voxel + point for
//                                                 datasets with no known FoV),
//           "num_classes": 0 (0 = the dataset's label map),
//           "moe": {"strategy": "moe", "noise": true, "noise_in_eval": false}}
//   Every net's backbone gets num_classes = C (set here, so heads always match the data).
// "data": {"train": {DataSourceConfig} (label fraction: "split_file" / "percent"), "val": {...}}
// "sms": {"loss": {"fused": {"ce"}, "range": {"ce", "lovasz", "boundary", "point_ce", "heads",
//                                             "ce_average", "boundary_unlabelled"},
//                  "voxel": {"ce", "lovasz", "labels"}, "point": {"ce"}},
//         "backbone_lr": 0.001 (the nets' trunks; heads and the MoE use optimizer.lr),
//         "eval_every": 0 (epochs; 0 = at the end)}
// "augment": {AugmentConfig} (one draw per scan, shared by all nets)
struct SmsConfig {
  std::vector<PartConfig> nets;
  int64_t num_classes = 0;
  MoELayerOptions moe{1, 3};  // dim set to C by the model
  DataSourceConfig train_data;
  std::optional<DataSourceConfig> val_data;
  SmsLossWeights weights;
  SmsLossForms forms;
  double backbone_lr = 0.001;
  int64_t eval_every = 0;
  AugmentConfig augment;

  static SmsConfig read(config::ConfigObject& root);
  std::vector<std::string> net_names() const;
};

// <name>.backbone.* for every net (heads inside: "head." / "decode_head." / "frustum_heads."), moe.*.
class SmsModelImpl : public torch::nn::Module {
 public:
  SmsModelImpl(const SmsConfig& cfg, int64_t num_classes, bool load_weights, std::vector<std::string>* log = nullptr);
  std::vector<std::shared_ptr<backbones::Backbone>> nets;
  MoELayer moe{nullptr};
};
TORCH_MODULE(SmsModel);

// Everything one SMS forward produced; losses are filled by SmsTask::losses.
struct SmsForward {
  std::vector<backbones::BackboneOutput> outputs;  // per net
  std::vector<torch::Tensor> point_logits;         // per net [P, C] (what the MoE mixes)
  MoEOutput mix;                                   // fused [P, C], gates [P, E]
};

struct SmsEval {
  metrics::ConfusionMatrix fused{1};
  std::vector<metrics::ConfusionMatrix> nets;  // each net's own point logits
  int64_t scans = 0;
  nlohmann::json to_json(const std::vector<std::string>& class_names, const std::vector<std::string>& net_names) const;
};

class SmsTask : public LabelledTask {
 public:
  explicit SmsTask(SmsConfig cfg);

  std::shared_ptr<torch::nn::Module> build_model() override;
  TrainBatch make_batch(const BatchPlan& plan) const override;
  LossDict compute_loss(torch::nn::Module& model, const TrainBatch& batch) override;
  // The config's groups first, then per net: its heads at optimizer.lr, its trunk ("<name>.backbone.")
  // at sms.backbone_lr; the MoE falls in the default group (optimizer.lr).
  std::vector<ParamGroupConfig> param_groups(const OptimizerConfig& cfg) const override;

  SmsForward forward(SmsModelImpl& model, const data::Batch& batch) const;
  // The loss dict of a forward: "loss" = weighted sum of "fused.ce" and every "<net>" term;
  // "<net>.ce", "<net>.lovasz", "<net>.boundary", "<net>.point_ce" are the unweighted parts.
  LossDict losses(const SmsForward& f, const data::Batch& batch) const;
  // Fused (and per-net) predictions on every scan of `source` in eval mode, one scan at a time;
  // the gates are added to `by_class` (bins = ground-truth classes) when given.
  SmsEval evaluate(SmsModelImpl& model, const DataSource& source, analysis::ExpertLoading* by_class = nullptr,
                   int64_t max_scans = 0) const;
  analysis::ExpertLoading make_class_loading() const;

  const SmsConfig& config() const { return cfg_; }
  const std::vector<std::string>& build_log() const { return build_log_; }

 private:
  SmsConfig cfg_;
  std::vector<std::string> build_log_;
};

// One evaluation of the trainer's model on data.val: <work_dir>/eval.json (last), eval.jsonl
// (all) and, when `when` is "end", loadings/sms_class.{csv,png}.
std::optional<nlohmann::json> evaluate_on_val(SmsTask& task, Trainer& t, const std::string& when);

// The hook that runs it every `eval_every` epochs and at the end (lead rank).
using SmsEvalHook = TaskValidationHook<SmsTask>;

}  // namespace limoe::stages

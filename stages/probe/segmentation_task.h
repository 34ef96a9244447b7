// Single-view semantic segmentation on top of a (stage-1 or random) backbone: linear probing
// (`probe`: backbone frozen in eval mode, only a linear head trains) and plain fine-tuning
// (`finetune`: everything trains, no MoE), with the evaluation that reports mIoU.
// Not for: CML / SMS (several views, MoE) or the command line (tools/command_probe.cc).
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "backbones/backbone.h"
#include "limoe/config/config.h"
#include "limoe/metrics/confusion.h"
#include "stages/common/augment.h"
#include "stages/common/labelled_task.h"
#include "stages/common/dataset_config.h"
#include "stages/common/eval_record.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {

enum class SegmentationMode { kLinearProbe, kFinetune };

// The stage's keys (the engine reads "train", "optimizer", "scheduler", "init_from"):
// "model": {"backbone": {...registry...}, "num_classes": 0 (0 = the dataset's label map)}
// "data": {"train": {DataSourceConfig}, "val": {DataSourceConfig} (optional)}
// "<probe|finetune>": {"loss": {"ce": 1.0, "lovasz": 2.0},
//                      "cache_features": false (probe only: the frozen backbone's features of
//                        each training scan are computed once, unaugmented, and reused),
//                      "eval_every": 0 (epochs between evaluations on data.val; 0 = at the end)}
// "augment": {AugmentConfig} (ignored with cache_features)
// Where a segmentation model's classes come from: a Linear D -> C on the backbone's per-point
// features (ours, "head."), the backbone's own classifier (built with num_classes = C; upstream
// nets imported by `convert`, e.g. FRNet's FRHead), or none (a backbone alone, for init_from).
enum class SegmentationHead { kLinear, kBackbone, kNone };

// "linear" | "backbone" (model.head); throws naming `json_path` otherwise.
SegmentationHead segmentation_head_from_string(const std::string& s, const std::string& json_path);

struct SegmentationConfig {
  SegmentationMode mode = SegmentationMode::kLinearProbe;
  nlohmann::json backbone;
  int64_t num_classes = 0;
  SegmentationHead head = SegmentationHead::kLinear;  // model.head: "linear" (default) | "backbone"
  DataSourceConfig train_data;
  std::optional<DataSourceConfig> val_data;
  double ce_weight = 1.0;
  double lovasz_weight = 2.0;
  bool cache_features = false;
  int64_t eval_every = 0;
  AugmentConfig augment;

  // Reads "model", "data", the mode's section ("probe" or "finetune"), "augment", "description".
  static SegmentationConfig read(config::ConfigObject& root, SegmentationMode mode);
};

std::string to_string(SegmentationMode mode);

// backbone + head: the prefixes "backbone." (what init_from maps the stage-1 weights to) and
// "head." (kLinear only).
class SegmentationModelImpl : public torch::nn::Module {
 public:
  SegmentationModelImpl(const nlohmann::json& backbone, int64_t num_classes,
                        SegmentationHead head_kind = SegmentationHead::kLinear);
  // [P, C] logits of a batch input (either head kind).
  torch::Tensor logits(const backbones::BackboneInput& input);
  SegmentationHead head_kind = SegmentationHead::kLinear;
  // Per-point features [P, D] of a batch.
  torch::Tensor point_features(const data::Batch& batch);
  std::shared_ptr<backbones::Backbone> backbone;
  torch::nn::Linear head{nullptr};
};
TORCH_MODULE(SegmentationModel);

struct SegmentationEval {
  metrics::ConfusionMatrix confusion{1};
  int64_t scans = 0;
  nlohmann::json to_json(const std::vector<std::string>& class_names) const;
};

class SegmentationTask : public LabelledTask {
 public:
  explicit SegmentationTask(SegmentationConfig cfg);

  std::shared_ptr<torch::nn::Module> build_model() override;
  TrainBatch make_batch(const BatchPlan& plan) const override;
  LossDict compute_loss(torch::nn::Module& model, const TrainBatch& batch) override;
  NamedParameters trainable_parameters(torch::nn::Module& model) const override;
  void set_train_mode(torch::nn::Module& model) override;

  // Point predictions of `model` (eval mode, no grad) on every scan of `source`, one at a time.
  SegmentationEval evaluate(SegmentationModelImpl& model, const DataSource& source) const;

  const SegmentationConfig& config() const { return cfg_; }

 private:
  struct Cached {
    torch::Tensor feats;   // [N, D]
    torch::Tensor labels;  // [N]
  };
  bool frozen() const { return cfg_.mode == SegmentationMode::kLinearProbe; }
  SegmentationConfig cfg_;
  mutable std::mutex cache_mutex_;
  std::map<int64_t, Cached> cache_;
};

// One evaluation of the trainer's model on data.val: writes <work_dir>/eval.json (the last
// evaluation) and appends to <work_dir>/eval.jsonl, logs the mIoU.
std::optional<nlohmann::json> evaluate_on_val(SegmentationTask& task, Trainer& t, const std::string& when);

// The hook that runs it every `eval_every` epochs and at the end (lead rank).
using SegmentationEvalHook = TaskValidationHook<SegmentationTask>;

}  // namespace limoe::stages

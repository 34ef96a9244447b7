// Stage 2 of LiMoE, contrastive mixture learning (CML), as a Task for the trainer: frozen stage-1
// nets as experts, their 64-D embeddings brought to the points and mixed by the MoE layer, a
// student of one view distilled from the mixture by a superpoint contrastive loss; the gates are
// recorded per beam and per distance for the expert-loading analysis.
// Not for: the training loop (trainer.h), the command line (tools/command_mixture.cc) or SMS.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "limoe/config/config.h"
#include "limoe/geometry/image_pairing.h"
#include "stages/common/expert_loading.h"
#include "stages/common/augment.h"
#include "stages/common/expert_net.h"
#include "stages/losses/contrastive_loss.h"
#include "stages/common/moe_layer.h"
#include "stages/common/dataset_config.h"
#include "stages/common/superpixel_cache.h"
#include "stages/common/superpoint_setup.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {

// The stage's keys (the engine reads "train", "optimizer", "scheduler", "init_from"):
// "model": {"embed_dim": 64,
//           "experts": {"<name>": {"backbone": {...}, "init_from": {...} | null}, ...},
//           "use_experts": ["range", "voxel", "point"]   (2 or 3; the gates' column order),
//           "student": {"name": "voxel", "backbone": {...}, "init_from": {...} | null},
//           "moe": {"strategy": "moe" | "concat" | "add" | "average", "noise": true}}
// "data": {"train": {DataSourceConfig}}
// "cml": {"temperature": 0.07, "loss_form": "released" | "paper_eq3", "min_depth": 1.0,
//         "image": {"height": 224, "width": 448}, "superpixels": {...SLIC...},
//         "superpixel_cache": "", "augment_per_net": true,
//         "loadings": {"beam": {BeamBinning}, "distance": {DistanceBinning}}}
// "augment": {AugmentConfig}
struct CmlConfig {
  int64_t embed_dim = 64;
  std::vector<PartConfig> experts;
  PartConfig student;
  MoELayerOptions moe{64, 3};
  DataSourceConfig train_data;
  double temperature = losses::kDefaultTemperature;
  losses::ContrastiveForm form = losses::ContrastiveForm::kReleased;
  geometry::PairingOptions pairing;
  std::string superpixel_cache;
  // true: every expert and the student see their own augmentation of the scan ("multiple
  // respective views for each representation", paper appendix); false: one shared draw.
  bool augment_per_net = true;
  AugmentConfig augment;
  analysis::LoadingBinning loadings;

  static CmlConfig read(config::ConfigObject& root);
  std::vector<std::string> expert_names() const;
};

// experts.<name>.{backbone,head_3d} (frozen, eval mode), moe.*, student.{backbone,head_3d}.
// Downstream stages load "student.backbone.".
class CmlModelImpl : public torch::nn::Module {
 public:
  // load_weights: apply each part's init_from (false when a checkpoint will overwrite everything).
  CmlModelImpl(const CmlConfig& cfg, bool load_weights, std::vector<std::string>* log = nullptr);
  std::vector<EmbeddingNet> experts;
  MoELayer moe{nullptr};
  EmbeddingNet student{nullptr};
  std::shared_ptr<torch::nn::Module> experts_holder;
};
TORCH_MODULE(CmlModel);

// One CML batch (TrainBatch::extra): the student's view of every scan is TrainBatch::scans, the
// experts' views are `expert_inputs` (same points, same order, each its own augmentation).
// TrainBatch::tensors: "pair_points" [M] int64 (rows of the batch's points paired with a pixel),
// "pair_ids" [M] int64 (global superpixel id), "num_superpixels" [] int64, "beam_bin" [P] int64,
// "distance_bin" [P] int64 (from the unaugmented points).
struct CmlInputs {
  std::vector<data::Batch> expert_inputs;
};

struct CmlForward {
  torch::Tensor loss;
  torch::Tensor k_student, k_moe;  // [S, D] pooled over the kept superpixels
  torch::Tensor gates;             // [P, E] (detached)
  std::vector<torch::Tensor> expert_feats;  // E x [P, D] per-point expert embeddings
  int64_t kept = 0;
};

class CmlTask : public SuperpointTask {
 public:
  explicit CmlTask(CmlConfig cfg);

  std::shared_ptr<torch::nn::Module> build_model() override;
  TrainBatch make_batch(const BatchPlan& plan) const override;
  LossDict compute_loss(torch::nn::Module& model, const TrainBatch& batch) override;
  NamedParameters trainable_parameters(torch::nn::Module& model) const override;
  void set_train_mode(torch::nn::Module& model) override;

  // The whole forward (tests, analysis). Experts run without gradient.
  CmlForward forward(CmlModelImpl& model, const TrainBatch& batch) const;

  // Gates of the training steps so far, per beam and per distance (this rank's).
  analysis::ExpertLoading& beam_loading() { return beam_; }
  analysis::ExpertLoading& distance_loading() { return distance_; }
  // Experts + MoE in eval mode (clean gates unless moe.noise_in_eval) over the first `max_scans`
  // scans of `source` (0 = all), unaugmented; adds to `beam` and `distance`.
  void measure_loadings(CmlModelImpl& model, const DataSource& source, int64_t max_scans,
                        analysis::ExpertLoading& beam, analysis::ExpertLoading& distance) const;
  analysis::ExpertLoading make_beam_loading() const;
  analysis::ExpertLoading make_distance_loading() const;

  const CmlConfig& config() const { return cfg_; }
  // Messages of the last build_model (what each part loaded).
  const std::vector<std::string>& build_log() const { return build_log_; }

 private:
  CmlConfig cfg_;
  analysis::ExpertLoading beam_, distance_;
  std::vector<std::string> build_log_;
};

// Writes the training loadings (summed over ranks) to <work_dir>/loadings/cml_{beam,distance}.{csv,png}
// after training.
class CmlLoadingHook : public Hook {
 public:
  explicit CmlLoadingHook(CmlTask& task) : task_(task) {}
  void after_train(Trainer& t) override;

 private:
  CmlTask& task_;
};

}  // namespace limoe::stages

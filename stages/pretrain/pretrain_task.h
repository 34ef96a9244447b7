// Stage 1 of LiMoE (image-to-LiDAR, SLidR paradigm) as a Task for the trainer: camera views with
// cached SLIC superpixels and point-pixel pairs built on loader threads; the 3D backbone + 3D head
// against a frozen image encoder + 2D head; superpixel/superpoint pooling and the contrastive loss.
// Not for: the training loop (trainer.h) or the command line (tools/command_pretrain.cc).
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <memory>
#include <string>

#include "backbones/backbone.h"
#include "backbones/image_encoder.h"
#include "limoe/config/config.h"
#include "limoe/geometry/image_pairing.h"
#include "stages/common/augment.h"
#include "stages/losses/contrastive_loss.h"
#include "stages/common/dataset_config.h"
#include "stages/common/heads.h"
#include "stages/common/superpixel_cache.h"
#include "stages/common/superpoint_setup.h"
#include "stages/engine/trainer.h"
#include "stages/pretrain/superflow_config.h"

namespace limoe::stages {

// The stage's own keys (the engine reads "train", "optimizer", "scheduler", "init_from"):
// "model": {"backbone": {...registry...}, "image_encoder": {...}, "embed_dim": 64}
// "data": {"train": {DataSourceConfig}, "val": ignored (stage 1 has no validation)}
// "pretrain": {"temperature": 0.07, "loss_form": "released" | "paper_eq3", "min_depth": 1.0,
//              "image": {"height": 224, "width": 448, "flip": 0.5},
//              "superpixels": {"num_segments": 150, "ruler", "blur_sigma", "iterations",
//                              "min_element_percent"},
//              "superpixel_cache": "" (folder for PNGs; "" = memory only),
//              "paradigm": "slidr" | "superflow", "superflow": {SuperflowConfig}}
// "augment": {AugmentConfig} (points: flips, z-rotation, scale)
struct PretrainConfig {
  nlohmann::json backbone;
  nlohmann::json image_encoder;
  int64_t embed_dim = 64;
  DataSourceConfig train_data;
  double temperature = losses::kDefaultTemperature;
  losses::ContrastiveForm form = losses::ContrastiveForm::kReleased;
  geometry::PairingOptions pairing;
  double image_flip = 0.5;
  std::string superpixel_cache;
  AugmentConfig augment;
  Paradigm paradigm = Paradigm::kSlidr;
  SuperflowConfig superflow;  // read when paradigm is superflow ("pretrain.superflow")

  // Reads "model", "data", "pretrain", "augment" (and "description") from root; the caller reads
  // the engine's keys and calls root.finish().
  static PretrainConfig read(config::ConfigObject& root);
};

// backbone (3D net), image_encoder (frozen teacher), head_2d, head_3d: the parameter prefixes
// the checkpoints carry ("backbone." is what later stages load).
class PretrainModelImpl : public torch::nn::Module {
 public:
  PretrainModelImpl(const nlohmann::json& backbone, const nlohmann::json& image_encoder, int64_t embed_dim);
  std::shared_ptr<backbones::Backbone> backbone;
  std::shared_ptr<backbones::ImageEncoder> image_encoder;
  Head2d head_2d{nullptr};
  Head3d head_3d{nullptr};
};
TORCH_MODULE(PretrainModel);

// One batch of stage-1 inputs beside the collated scans (TrainBatch::tensors):
//   "images"      [V, 3, h, w] float32 normalised views of every camera of every scan
//   "pixel_ids"   [V, h, w] int64 global superpixel ids
//   "pair_points" [M] int64 rows of Batch::points paired with a pixel
//   "pair_ids"    [M] int64 global superpixel id of each pair's pixel
//   "num_superpixels" [] int64 size of the global id space
// What compute_loss returns besides "loss": "kept_superpixels" (superpixels with >= 1 pair).
struct PretrainForward {
  torch::Tensor loss;
  torch::Tensor k, q;        // pooled embeddings of the kept superpixels
  int64_t kept = 0;
  int64_t pairs = 0;
};

// The whole stage-1 forward on a batch of collate_pretrain: backbone -> 3D head (per voxel for
// voxel nets, per point otherwise), frozen encoder (no grad) -> 2D head, pooling, loss.
PretrainForward pretrain_forward(PretrainModelImpl& model, const TrainBatch& batch, double temperature,
                                 losses::ContrastiveForm form);

class PretrainTask : public SuperpointTask {
 public:
  explicit PretrainTask(PretrainConfig cfg);

  std::shared_ptr<torch::nn::Module> build_model() override;
  TrainBatch make_batch(const BatchPlan& plan) const override;
  LossDict compute_loss(torch::nn::Module& model, const TrainBatch& batch) override;
  NamedParameters trainable_parameters(torch::nn::Module& model) const override;
  void set_train_mode(torch::nn::Module& model) override;

  // pretrain_forward with this config's temperature and loss form.
  PretrainForward forward(PretrainModelImpl& model, const TrainBatch& batch) const;

  const PretrainConfig& config() const { return cfg_; }

 private:
  PretrainConfig cfg_;
};

// One scan ready for stage 1: points augmented, one view per camera (superpixels, pairs).
struct PretrainItem {
  data::Scan scan;                          // augmented points; camera images dropped
  std::vector<geometry::CameraView> views;  // one per camera, flipped or not
};

// Draws the point augmentation (4 draws), builds the view of every camera of `scan` from the
// unaugmented scan (the augmentation moves lidar_to_cam along, so pairs do not change), takes
// the superpixels from `cache` (keyed by scan.id and camera name), flips each view with
// probability `flip` (one draw per camera), then applies the augmentation. Throws naming
// scan.source when the scan has no camera.
PretrainItem make_pretrain_item(const data::Scan& scan, const geometry::PairingOptions& pairing, double flip,
                                const AugmentConfig& augment, SuperpixelCache& cache, Rng& rng);

// make_pretrain_item with the superpixel source spelled out (the same draws in the same order):
// kSlic takes SLIC segments from `cache`; kClassMask makes each camera's class mask its
// superpixels (class_superpixels; num_superpixels = num_classes + 1 in every view). `flipped`,
// when given, receives whether each view was mirrored.
PretrainItem make_frame_item(const data::Scan& scan, const geometry::PairingOptions& pairing, double flip,
                             const AugmentConfig& augment, SuperpixelSource source, int64_t num_classes,
                             SuperpixelCache& cache, Rng& rng, std::vector<bool>* flipped = nullptr);

// Collates items into the batch tensors above (global superpixel ids per view, pair rows offset
// by the scan's first point row).
TrainBatch collate_pretrain(std::vector<PretrainItem> items);

}  // namespace limoe::stages

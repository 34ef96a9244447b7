// `pretrain-2d`: trains the built-in SmallCnnEncoder as a per-pixel classifier (1x1 conv on its
// features, CE) on the synthetic world's camera images and class masks. This is the documented
// stand-in for ImageNet / DINOv2 teacher weights where none can be downloaded; stage 1 then loads
// "image_encoder." from its checkpoint. Not for: the stage-1 loss or any 3D net.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <memory>
#include <optional>

#include "backbones/image_encoder.h"
#include "limoe/config/config.h"
#include "limoe/geometry/image_pairing.h"
#include "limoe/metrics/confusion.h"
#include "stages/common/dataset_config.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {

// "model": {"image_encoder": {"type": "small_cnn", ...}}
// "data": {"train": {DataSourceConfig}, "val": {DataSourceConfig} (optional: pixel mIoU at the end)}
// "pretrain_2d": {"image": {"height": 224, "width": 448, "flip": 0.5, "mean", "std"}}
struct Pretrain2dConfig {
  nlohmann::json image_encoder;
  DataSourceConfig train_data;
  std::optional<DataSourceConfig> val_data;
  geometry::PairingOptions image;  // only the size and normalisation are used
  double flip = 0.5;

  static Pretrain2dConfig read(config::ConfigObject& root);
};

// image_encoder (what stage 1 loads) + classifier (1x1 conv to the classes, dropped later).
class Pretrain2dModelImpl : public torch::nn::Module {
 public:
  Pretrain2dModelImpl(const nlohmann::json& image_encoder, int64_t num_classes);
  // images [V, 3, h, w] -> logits [V, C, h, w] (bilinear upsampling of the stride-4 scores).
  torch::Tensor forward(const torch::Tensor& images);
  std::shared_ptr<backbones::ImageEncoder> image_encoder;
  torch::nn::Conv2d classifier{nullptr};
};
TORCH_MODULE(Pretrain2dModel);

// Batch tensors: "images" [V, 3, h, w] float32, "masks" [V, h, w] int64 (ignore = C).
class Pretrain2dTask : public Task {
 public:
  explicit Pretrain2dTask(Pretrain2dConfig cfg);
  std::shared_ptr<torch::nn::Module> build_model() override;
  int64_t dataset_size() const override { return data_->size(); }
  TrainBatch make_batch(const BatchPlan& plan) const override;
  LossDict compute_loss(torch::nn::Module& model, const TrainBatch& batch) override;

  // Pixel confusion matrix of `model` (eval mode) over every camera of `source`.
  metrics::ConfusionMatrix evaluate(Pretrain2dModelImpl& model, const DataSource& source) const;

  int64_t num_classes() const { return num_classes_; }
  const Pretrain2dConfig& config() const { return cfg_; }

 private:
  // Resized, normalised image and mask of every camera of scan `index` of `source`.
  void add_views(const DataSource& source, int64_t index, Rng* rng, std::vector<at::Tensor>& images,
                 std::vector<at::Tensor>& masks) const;
  Pretrain2dConfig cfg_;
  std::shared_ptr<DataSource> data_;
  int64_t num_classes_ = 0;
};

}  // namespace limoe::stages

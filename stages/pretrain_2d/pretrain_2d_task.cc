// Pretrain2dTask: camera images + class masks -> per-pixel CE on the small CNN's features.
#include "stages/pretrain_2d/pretrain_2d_task.h"

#include <stdexcept>

#include "stages/losses/cross_entropy.h"

namespace limoe::stages {

Pretrain2dConfig Pretrain2dConfig::read(config::ConfigObject& root) {
  Pretrain2dConfig c;
  root.get<std::string>("description", "");
  {
    auto model = root.object("model");
    c.image_encoder = model.raw("image_encoder");
    model.finish();
  }
  if (!c.image_encoder.is_object() || c.image_encoder.value("type", "") != "small_cnn")
    throw std::runtime_error(root.source() + ": model.image_encoder.type: pretrain-2d trains the built-in "
                             "\"small_cnn\" encoder (a TorchScript teacher is used frozen as it is)");
  {
    DataParts d = DataParts::read(root, ValData::kRead);
    c.train_data = std::move(d.train);
    c.val_data = std::move(d.val);
  }
  if (root.has("pretrain_2d")) {
    auto p = root.object("pretrain_2d");
    if (p.has("image")) {
      auto im = p.object("image");
      c.image.height = im.get<int64_t>("height", c.image.height);
      c.image.width = im.get<int64_t>("width", c.image.width);
      c.flip = im.get<double>("flip", c.flip);
      if (im.has("mean")) {
        const auto v = im.require<std::vector<double>>("mean");
        if (v.size() != 3) im.fail("mean", "expected 3 numbers");
        c.image.mean = {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
      }
      if (im.has("std")) {
        const auto v = im.require<std::vector<double>>("std");
        if (v.size() != 3) im.fail("std", "expected 3 numbers");
        c.image.stddev = {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
      }
      if (c.image.height < 8 || c.image.width < 8) im.fail("height", "image size must be at least 8x8");
      if (!(c.flip >= 0 && c.flip <= 1)) im.fail("flip", "probability must be in [0, 1]");
      im.finish();
    }
    p.finish();
  }
  c.image.compute_superpixels = false;
  return c;
}

Pretrain2dModelImpl::Pretrain2dModelImpl(const nlohmann::json& encoder_cfg, int64_t num_classes) {
  TORCH_CHECK(num_classes > 0, "pretrain-2d: the dataset has no classes");
  image_encoder = register_module("image_encoder", backbones::build_image_encoder(encoder_cfg, "model.image_encoder"));
  classifier = register_module(
      "classifier", torch::nn::Conv2d(torch::nn::Conv2dOptions(image_encoder->feature_dim(), num_classes, 1)));
}

torch::Tensor Pretrain2dModelImpl::forward(const torch::Tensor& images) {
  torch::Tensor logits = classifier->forward(image_encoder->forward(images));
  return torch::nn::functional::interpolate(logits, torch::nn::functional::InterpolateFuncOptions()
                                                        .size(std::vector<int64_t>{images.size(2), images.size(3)})
                                                        .mode(torch::kBilinear)
                                                        .align_corners(false));
}

Pretrain2dTask::Pretrain2dTask(Pretrain2dConfig cfg)
    : cfg_(std::move(cfg)), data_(std::make_shared<DataSource>(cfg_.train_data)) {
  num_classes_ = data_->label_map().num_classes();
}

std::shared_ptr<torch::nn::Module> Pretrain2dTask::build_model() {
  return std::make_shared<Pretrain2dModelImpl>(cfg_.image_encoder, num_classes_);
}

void Pretrain2dTask::add_views(const DataSource& source, int64_t index, Rng* rng, std::vector<at::Tensor>& images,
                               std::vector<at::Tensor>& masks) const {
  const data::Scan scan = source.get(index);
  int64_t used = 0;
  for (const auto& cam : scan.cameras) {
    if (!cam.class_mask.defined()) continue;
    geometry::CameraView v = geometry::make_camera_view(scan, cam, cfg_.image);
    if (rng && rng->bernoulli(cfg_.flip)) {
      v.image = v.image.flip({2});
      v.class_mask = v.class_mask.flip({1});
    }
    images.push_back(v.image);
    masks.push_back(v.class_mask);
    ++used;
  }
  if (used == 0)
    throw std::runtime_error(scan.source + ": pretrain-2d needs camera images with class masks (the synthetic "
                             "world writes <image>.mask.png); this scan has none");
}

TrainBatch Pretrain2dTask::make_batch(const BatchPlan& plan) const {
  std::vector<at::Tensor> images, masks;
  for (const auto& ref : plan.items) {
    Rng rng = ref.rng();
    add_views(*data_, ref.index, &rng, images, masks);
  }
  TrainBatch b;
  b.plan = plan;
  b.tensors["images"] = at::stack(images);
  b.tensors["masks"] = at::stack(masks);
  return b;
}

LossDict Pretrain2dTask::compute_loss(torch::nn::Module& model, const TrainBatch& batch) {
  auto* m = dynamic_cast<Pretrain2dModelImpl*>(&model);
  if (!m) throw std::runtime_error("pretrain-2d: the model is not a Pretrain2dModel");
  const torch::Tensor logits = m->forward(batch.tensors.at("images"));
  LossDict d;
  d["loss"] = losses::cross_entropy(logits, batch.tensors.at("masks"), num_classes_);
  return d;
}

metrics::ConfusionMatrix Pretrain2dTask::evaluate(Pretrain2dModelImpl& model, const DataSource& source) const {
  torch::NoGradGuard no_grad;
  const bool was_training = model.is_training();
  model.eval();
  metrics::ConfusionMatrix cm(num_classes_);
  for (int64_t i = 0; i < source.size(); ++i) {
    std::vector<at::Tensor> images, masks;
    add_views(source, i, nullptr, images, masks);
    const at::Tensor pred = model.forward(at::stack(images)).argmax(1);
    cm.update(pred.reshape({-1}), at::stack(masks).reshape({-1}));
  }
  if (was_training) model.train();
  return cm;
}

}  // namespace limoe::stages

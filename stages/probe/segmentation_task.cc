// SegmentationTask: probe / finetune batches, losses, the feature cache and evaluation.
#include "stages/probe/segmentation_task.h"

#include <cstdio>
#include <stdexcept>

#include "backbones/registry.h"
#include "stages/common/eval_record.h"
#include "stages/losses/cross_entropy.h"
#include "stages/losses/lovasz_softmax.h"

namespace limoe::stages {
namespace {

// What make_batch hands compute_loss besides the collated scans.
struct SegmentationItems {
  std::vector<int64_t> indices;   // dataset index of every item, in batch order
  std::vector<int64_t> scan_slot; // position in TrainBatch::scans of each item, -1 when cached
};

}  // namespace

std::string to_string(SegmentationMode mode) { return mode == SegmentationMode::kLinearProbe ? "probe" : "finetune"; }

SegmentationConfig SegmentationConfig::read(config::ConfigObject& root, SegmentationMode mode) {
  SegmentationConfig c;
  c.mode = mode;
  root.get<std::string>("description", "");
  {
    auto model = root.object("model");
    c.backbone = model.raw("backbone");
    c.num_classes = model.get<int64_t>("num_classes", c.num_classes);
    if (c.num_classes < 0) model.fail("num_classes", "must be >= 0");
    c.head = segmentation_head_from_string(model.get<std::string>("head", "linear"), model.key_path("head"));
    model.finish();
  }
  {
    DataParts d = DataParts::read(root, ValData::kRead);
    c.train_data = std::move(d.train);
    c.val_data = std::move(d.val);
  }
  check_sweep_channels(c.backbone, "model.backbone", c.train_data);
  if (c.val_data) check_sweep_channels(c.backbone, "model.backbone", *c.val_data);
  const std::string section = to_string(mode);
  if (root.has(section)) {
    auto s = root.object(section);
    if (s.has("loss")) {
      auto l = s.object("loss");
      c.ce_weight = l.get<double>("ce", c.ce_weight);
      c.lovasz_weight = l.get<double>("lovasz", c.lovasz_weight);
      if (!(c.ce_weight >= 0) || !(c.lovasz_weight >= 0)) l.fail("ce", "loss weights must be >= 0");
      if (c.ce_weight + c.lovasz_weight <= 0) l.fail("ce", "at least one loss weight must be > 0");
      l.finish();
    }
    if (mode == SegmentationMode::kLinearProbe) c.cache_features = s.get<bool>("cache_features", c.cache_features);
    c.eval_every = s.get<int64_t>("eval_every", c.eval_every);
    if (c.eval_every < 0) s.fail("eval_every", "must be >= 0");
    s.finish();
  }
  const std::string other = mode == SegmentationMode::kLinearProbe ? "finetune" : "probe";
  if (root.has(other))
    root.fail(other, "belongs to `limoe_train " + other + "`; this run is `" + section + "`");
  c.augment = AugmentConfig::read_section(root);
  return c;
}

SegmentationHead segmentation_head_from_string(const std::string& s, const std::string& json_path) {
  if (s == "linear") return SegmentationHead::kLinear;
  if (s == "backbone") return SegmentationHead::kBackbone;
  throw std::runtime_error(json_path + ": expected \"linear\" or \"backbone\", got \"" + s + "\"");
}

SegmentationModelImpl::SegmentationModelImpl(const nlohmann::json& backbone_cfg, int64_t num_classes,
                                             SegmentationHead kind)
    : head_kind(kind) {
  if (kind != SegmentationHead::kNone)
    TORCH_CHECK(num_classes > 0, "segmentation model: num_classes must be > 0");
  nlohmann::json cfg = backbone_cfg;
  if (kind == SegmentationHead::kBackbone) {
    nlohmann::json& b = cfg.contains("model") ? cfg["model"]["backbone"] : cfg;
    b["num_classes"] = num_classes;
  }
  backbone = register_module("backbone", backbones::build_backbone(cfg, "model.backbone"));
  if (kind == SegmentationHead::kLinear)
    head = register_module("head", torch::nn::Linear(backbone->feature_dim(), num_classes));
}

torch::Tensor SegmentationModelImpl::logits(const backbones::BackboneInput& input) {
  backbones::BackboneOutput out = backbone->forward(input);
  if (head) return head->forward(out.point_feats);
  TORCH_CHECK(out.logits.defined(), "segmentation model: the backbone gave no logits (no head)");
  return out.logits;
}

torch::Tensor SegmentationModelImpl::point_features(const data::Batch& batch) {
  return backbone->forward(backbones::BackboneInput::from_batch(batch)).point_feats;
}

nlohmann::json SegmentationEval::to_json(const std::vector<std::string>& names) const {
  nlohmann::json j = confusion_summary(confusion, names);
  j["scans"] = scans;
  j["points"] = confusion.total();
  return j;
}

SegmentationTask::SegmentationTask(SegmentationConfig cfg)
    : LabelledTask(cfg.train_data, cfg.val_data, cfg.num_classes), cfg_(std::move(cfg)) {}

std::shared_ptr<torch::nn::Module> SegmentationTask::build_model() {
  if (cfg_.head != SegmentationHead::kLinear)
    throw std::runtime_error("model.head: \"backbone\" is for evaluating imported nets; probe and finetune "
                             "train a linear head (init_from an imported checkpoint with \"backbone.head.\": null)");
  auto m = std::make_shared<SegmentationModelImpl>(cfg_.backbone, num_classes_);
  if (frozen())
    for (auto& p : m->backbone->parameters()) p.set_requires_grad(false);
  return m;
}

TrainBatch SegmentationTask::make_batch(const BatchPlan& plan) const {
  auto items = std::make_shared<SegmentationItems>();
  std::vector<data::Scan> scans;
  for (const auto& ref : plan.items) {
    items->indices.push_back(ref.index);
    if (cfg_.cache_features) {
      std::lock_guard<std::mutex> lock(cache_mutex_);
      if (cache_.count(ref.index)) {
        items->scan_slot.push_back(-1);
        continue;
      }
    }
    data::Scan scan = train_->get(ref.index);
    if (!scan.has_labels()) throw std::runtime_error(scan.source + ": " + to_string(cfg_.mode) + " needs point labels");
    for (auto& cam : scan.cameras) cam.image = cam.class_mask = at::Tensor();
    if (!cfg_.cache_features) {
      Rng rng = ref.rng();
      scan = augment_scan(scan, cfg_.augment, rng);
    }
    items->scan_slot.push_back(static_cast<int64_t>(scans.size()));
    scans.push_back(std::move(scan));
  }
  TrainBatch b;
  b.plan = plan;
  if (!scans.empty()) b.scans = data::collate(std::move(scans));
  b.extra = items;
  return b;
}

LossDict SegmentationTask::compute_loss(torch::nn::Module& model, const TrainBatch& batch) {
  auto* m = dynamic_cast<SegmentationModelImpl*>(&model);
  if (!m) throw std::runtime_error(to_string(cfg_.mode) + ": the model is not a SegmentationModel");
  const auto items = std::any_cast<std::shared_ptr<SegmentationItems>>(batch.extra);
  torch::Tensor feats, labels;
  if (cfg_.cache_features) {
    std::vector<torch::Tensor> f, l;
    for (size_t i = 0; i < items->indices.size(); ++i) {
      const int64_t index = items->indices[i];
      {
        std::lock_guard<std::mutex> lock(cache_mutex_);
        auto it = cache_.find(index);
        if (it != cache_.end()) {
          f.push_back(it->second.feats);
          l.push_back(it->second.labels);
          continue;
        }
      }
      const int64_t slot = items->scan_slot[i];
      if (slot < 0) throw std::runtime_error("probe: scan " + std::to_string(index) + " is neither cached nor loaded");
      // One scan at a time: the cached features then do not depend on which scans shared the
      // batch (bit-identical reruns and resumes).
      data::Batch one = data::collate({batch.scans.scans[static_cast<size_t>(slot)]});
      Cached c;
      {
        torch::NoGradGuard no_grad;
        m->backbone->eval();
        c.feats = m->point_features(one).detach();
      }
      c.labels = one.labels;
      {
        std::lock_guard<std::mutex> lock(cache_mutex_);
        cache_.emplace(index, c);
      }
      f.push_back(c.feats);
      l.push_back(c.labels);
    }
    feats = torch::cat(f);
    labels = torch::cat(l);
  } else if (frozen()) {
    torch::NoGradGuard no_grad;
    feats = m->point_features(batch.scans);
    labels = batch.scans.labels;
  } else {
    feats = m->point_features(batch.scans);
    labels = batch.scans.labels;
  }
  if (!labels.defined()) throw std::runtime_error(to_string(cfg_.mode) + ": the batch has no labels");
  const torch::Tensor logits = m->head->forward(feats);
  LossDict d;
  torch::Tensor loss = torch::zeros({}, logits.options());
  if (cfg_.ce_weight > 0) {
    d["ce"] = losses::cross_entropy(logits, labels, num_classes_);
    loss = loss + cfg_.ce_weight * d["ce"];
  }
  if (cfg_.lovasz_weight > 0) {
    d["lovasz"] = losses::lovasz_softmax(logits, labels, num_classes_);
    loss = loss + cfg_.lovasz_weight * d["lovasz"];
  }
  d["loss"] = loss;
  return d;
}

NamedParameters SegmentationTask::trainable_parameters(torch::nn::Module& model) const {
  NamedParameters out;
  for (const auto& p : model.named_parameters(true)) {
    if (frozen() && p.key().rfind("head.", 0) != 0) continue;
    if (p.value().requires_grad()) out.emplace_back(p.key(), p.value());
  }
  return out;
}

void SegmentationTask::set_train_mode(torch::nn::Module& model) {
  model.train();
  // Linear probing keeps the backbone in eval mode: BN statistics and dropout frozen (docs/upstream.md 5.6).
  if (frozen())
    if (auto* m = dynamic_cast<SegmentationModelImpl*>(&model)) m->backbone->eval();
}

SegmentationEval SegmentationTask::evaluate(SegmentationModelImpl& model, const DataSource& source) const {
  SegmentationEval e;
  e.confusion = metrics::ConfusionMatrix(num_classes_);
  for_each_eval_scan(model, source, 0, [&](const data::Batch& one) {
    const torch::Tensor pred = model.head->forward(model.point_features(one)).argmax(1);
    e.confusion.update(pred, one.labels);
    ++e.scans;
  });
  return e;
}

std::optional<nlohmann::json> evaluate_on_val(SegmentationTask& task, Trainer& t, const std::string& when) {
  auto* m = dynamic_cast<SegmentationModelImpl*>(&t.model());
  if (!m) return std::nullopt;
  const SegmentationEval e = task.evaluate(*m, *task.val_data());
  nlohmann::json record = write_eval_record(t, e.to_json(task.class_names()), when, to_string(task.config().mode));
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f", record["miou"].get<double>());
  t.log("eval (" + when + ", step " + std::to_string(t.step()) + ") on " + std::to_string(e.scans) +
        " scans: mIoU " + buf);
  return record;
}

}  // namespace limoe::stages

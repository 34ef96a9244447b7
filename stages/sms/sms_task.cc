// SmsTask: config reading, the nets + MoE model, per-view losses on projected labels, parameter
// groups, evaluation from the fused logits and the class loadings.
#include "stages/sms/sms_task.h"

#include <ATen/ATen.h>

#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "backbones/registry.h"
#include "stages/common/eval_record.h"
#include "stages/losses/boundary_loss.h"
#include "stages/losses/cross_entropy.h"
#include "stages/losses/lovasz_softmax.h"
#include "stages/sms/projected_labels.h"

namespace limoe::stages {
namespace {

SmsModelImpl& as_sms(torch::nn::Module& model) {
  auto* m = dynamic_cast<SmsModelImpl*>(&model);
  if (!m) throw std::runtime_error("sms: the model is not an SmsModel");
  return *m;
}

double weight(config::ConfigObject& o, const std::string& key, double fallback) {
  const double w = o.get<double>(key, fallback);
  if (!(w >= 0)) o.fail(key, "loss weights must be >= 0");
  return w;
}

// A two-way choice: true for `yes` (the default), false for `no`; anything else fails naming the key.
bool sms_choice(config::ConfigObject& o, const std::string& key, const std::string& yes, const std::string& no,
                bool fallback) {
  const std::string v = o.get<std::string>(key, fallback ? yes : no);
  if (v != yes && v != no) o.fail(key, "must be \"" + yes + "\" or \"" + no + "\", got \"" + v + "\"");
  return v == yes;
}

void read_weights(config::ConfigObject l, SmsLossWeights& w, SmsLossForms& forms) {
  if (l.has("fused")) {
    auto o = l.object("fused");
    w.fused_ce = weight(o, "ce", w.fused_ce);
    o.finish();
  }
  if (l.has("range")) {
    auto o = l.object("range");
    w.range_ce = weight(o, "ce", w.range_ce);
    w.range_lovasz = weight(o, "lovasz", w.range_lovasz);
    w.range_boundary = weight(o, "boundary", w.range_boundary);
    w.range_point_ce = weight(o, "point_ce", w.range_point_ce);
    forms.range_heads_sum = sms_choice(o, "heads", "sum", "mean", forms.range_heads_sum);
    forms.range_ce_over_all = sms_choice(o, "ce_average", "all_pixels", "labelled", forms.range_ce_over_all);
    forms.range_boundary_as_class =
        sms_choice(o, "boundary_unlabelled", "as_class", "masked", forms.range_boundary_as_class);
    o.finish();
  }
  if (l.has("voxel")) {
    auto o = l.object("voxel");
    w.voxel_ce = weight(o, "ce", w.voxel_ce);
    w.voxel_lovasz = weight(o, "lovasz", w.voxel_lovasz);
    forms.voxel_first_point = sms_choice(o, "labels", "first_point", "vote", forms.voxel_first_point);
    o.finish();
  }
  if (l.has("point")) {
    auto o = l.object("point");
    w.point_ce = weight(o, "ce", w.point_ce);
    o.finish();
  }
  l.finish();
}

// Sum (FRNet: each frustum head's losses are separate terms of the total) or mean of f over the
// range-image heads.
template <typename F>
torch::Tensor reduce_over_heads(const std::vector<at::Tensor>& heads, bool sum, F f) {
  torch::Tensor acc;
  for (const auto& h : heads) acc = acc.defined() ? acc + f(h) : f(h);
  return sum ? acc : acc / static_cast<double>(heads.size());
}

}  // namespace

SmsConfig SmsConfig::read(config::ConfigObject& root) {
  SmsConfig c;
  root.get<std::string>("description", "");
  {
    auto model = root.object("model");
    c.nets = read_parts(model, "nets", "use", true, 2, 3);
    c.num_classes = model.get<int64_t>("num_classes", c.num_classes);
    if (c.num_classes < 0) model.fail("num_classes", "must be >= 0");
    c.moe = MoELayerOptions(1, static_cast<int64_t>(c.nets.size()));
    if (model.has("moe")) {
      auto m = model.object("moe");
      c.moe = MoELayerOptions::from_config(m, 1, static_cast<int64_t>(c.nets.size()));
      m.finish();
    }
    model.finish();
  }
  {
    DataParts d = DataParts::read(root, ValData::kRead);
    c.train_data = std::move(d.train);
    c.val_data = std::move(d.val);
  }
  for (const PartConfig& net : c.nets) {
    check_sweep_channels(net.backbone, "model.nets." + net.name + ".backbone", c.train_data);
    if (c.val_data) check_sweep_channels(net.backbone, "model.nets." + net.name + ".backbone", *c.val_data);
  }
  if (root.has("sms")) {
    auto s = root.object("sms");
    if (s.has("loss")) read_weights(s.object("loss"), c.weights, c.forms);
    c.backbone_lr = s.get<double>("backbone_lr", c.backbone_lr);
    if (!(c.backbone_lr >= 0)) s.fail("backbone_lr", "must be >= 0");
    c.eval_every = s.get<int64_t>("eval_every", c.eval_every);
    if (c.eval_every < 0) s.fail("eval_every", "must be >= 0");
    s.finish();
  }
  c.augment = AugmentConfig::read_section(root);
  return c;
}

std::vector<std::string> SmsConfig::net_names() const {
  std::vector<std::string> out;
  for (const auto& n : nets) out.push_back(n.name);
  return out;
}

SmsModelImpl::SmsModelImpl(const SmsConfig& cfg, int64_t num_classes, bool load_weights, std::vector<std::string>* log) {
  TORCH_CHECK(num_classes > 0, "SmsModel: num_classes must be > 0");
  for (const auto& part : cfg.nets) {
    nlohmann::json b = part.backbone;
    b["num_classes"] = num_classes;  // every net's heads predict the dataset's C classes
    const std::string path = "model.nets." + part.name;
    auto holder = std::make_shared<torch::nn::Module>("SmsNet");
    auto net = holder->register_module("backbone", backbones::build_backbone(b, path + ".backbone"));
    register_module(part.name, holder);
    if (load_weights && part.init_from) {
      const std::string s = load_part(*holder, *part.init_from, path);
      if (log) log->push_back(part.name + " from " + part.init_from->path + ": " + s);
    } else if (log) {
      log->push_back(part.name + ": random weights (no init_from)");
    }
    nets.push_back(net);
  }
  MoELayerOptions o = cfg.moe;
  o.dim(num_classes);
  moe = register_module("moe", MoELayer(o));
}

nlohmann::json SmsEval::to_json(const std::vector<std::string>& class_names, const std::vector<std::string>& net_names) const {
  nlohmann::json j = confusion_summary(fused, class_names);
  nlohmann::json by_net = nlohmann::json::object();
  for (size_t i = 0; i < nets.size() && i < net_names.size(); ++i)
    by_net[net_names[i]] = {{"miou", 100.0 * nets[i].miou()}, {"accuracy", 100.0 * nets[i].accuracy()}};
  j["nets"] = by_net;
  j["scans"] = scans;
  j["points"] = fused.total();
  return j;
}

SmsTask::SmsTask(SmsConfig cfg) : LabelledTask(cfg.train_data, cfg.val_data, cfg.num_classes), cfg_(std::move(cfg)) {}

std::shared_ptr<torch::nn::Module> SmsTask::build_model() {
  build_log_.clear();
  return std::make_shared<SmsModelImpl>(cfg_, num_classes_, true, &build_log_);
}

TrainBatch SmsTask::make_batch(const BatchPlan& plan) const {
  std::vector<data::Scan> scans;
  for (const auto& ref : plan.items) {
    data::Scan scan = train_->get(ref.index);
    if (!scan.has_labels()) throw std::runtime_error(scan.source + ": sms needs point labels");
    scan.cameras.clear();
    Rng rng = ref.rng();
    scans.push_back(augment_scan(scan, cfg_.augment, rng));
  }
  TrainBatch b;
  b.plan = plan;
  b.scans = data::collate(std::move(scans));
  return b;
}

SmsForward SmsTask::forward(SmsModelImpl& m, const data::Batch& batch) const {
  const backbones::BackboneInput in = backbones::BackboneInput::from_batch(batch);
  SmsForward f;
  for (size_t i = 0; i < m.nets.size(); ++i) {
    backbones::BackboneOutput out = m.nets[i]->forward(in);
    if (!out.logits.defined())
      throw std::runtime_error("sms: net " + cfg_.nets[i].name + " (" + m.nets[i]->type_name() + ") gave no point logits");
    f.point_logits.push_back(out.logits);
    f.outputs.push_back(std::move(out));
  }
  f.mix = m.moe->forward(f.point_logits);
  return f;
}

LossDict SmsTask::losses(const SmsForward& f, const data::Batch& batch) const {
  if (!batch.labels.defined()) throw std::runtime_error("sms: the batch has no labels");
  const at::Tensor& labels = batch.labels;
  const int64_t C = num_classes_;
  const SmsLossWeights& w = cfg_.weights;
  LossDict d;
  d["fused.ce"] = losses::cross_entropy(f.mix.fused, labels, C);
  torch::Tensor loss = w.fused_ce * d["fused.ce"];
  for (size_t i = 0; i < f.outputs.size(); ++i) {
    const std::string& name = cfg_.nets[i].name;
    const std::string& kind = cfg_.nets[i].loss;
    const backbones::BackboneOutput& out = f.outputs[i];
    torch::Tensor term;
    if (kind == "range") {
      if (out.range_logits.empty() || !out.range_rows.defined())
        throw std::runtime_error("sms: net " + name + " has loss \"range\" but gives no range-image logits (use FRNet)");
      const auto& first = out.range_logits[0];
      const at::Tensor pix = range_image_labels(labels, batch.batch_index, out.range_rows, out.range_cols, first.size(0),
                                                first.size(2), first.size(3), C);
      const SmsLossForms& fm = cfg_.forms;
      const bool sum = fm.range_heads_sum;
      d[name + ".ce"] = reduce_over_heads(out.range_logits, sum, [&](const at::Tensor& h) {
        return fm.range_ce_over_all ? losses::cross_entropy_over_all(h, pix, C) : losses::cross_entropy(h, pix, C);
      });
      d[name + ".lovasz"] =
          reduce_over_heads(out.range_logits, sum, [&](const at::Tensor& h) { return losses::lovasz_softmax(h, pix, C); });
      d[name + ".boundary"] = reduce_over_heads(out.range_logits, sum, [&](const at::Tensor& h) {
        return fm.range_boundary_as_class ? losses::boundary_loss_unlabelled_as_class(h, pix, C)
                                          : losses::boundary_loss(h, pix, C);
      });
      d[name + ".point_ce"] = losses::cross_entropy(out.logits, labels, C);
      term = w.range_ce * d[name + ".ce"] + w.range_lovasz * d[name + ".lovasz"] + w.range_boundary * d[name + ".boundary"] +
             w.range_point_ce * d[name + ".point_ce"];
    } else if (kind == "voxel") {
      if (!out.voxel_logits.defined() || !out.point_to_voxel.defined())
        throw std::runtime_error("sms: net " + name + " has loss \"voxel\" but gives no voxel logits (use a voxel net)");
      const int64_t nv = out.voxel_logits.size(0);
      const at::Tensor vl = cfg_.forms.voxel_first_point ? first_point_labels(labels, out.point_to_voxel, nv, C)
                                                         : majority_labels(labels, out.point_to_voxel, nv, C);
      d[name + ".ce"] = losses::cross_entropy(out.voxel_logits, vl, C);
      d[name + ".lovasz"] = losses::lovasz_softmax(out.voxel_logits, vl, C);
      term = w.voxel_ce * d[name + ".ce"] + w.voxel_lovasz * d[name + ".lovasz"];
    } else {
      d[name + ".ce"] = losses::cross_entropy(out.logits, labels, C);
      term = w.point_ce * d[name + ".ce"];
    }
    d[name] = term;
    loss = loss + term;
  }
  d["loss"] = loss;
  return d;
}

LossDict SmsTask::compute_loss(torch::nn::Module& model, const TrainBatch& batch) {
  SmsModelImpl& m = as_sms(model);
  const SmsForward f = forward(m, batch.scans);
  LossDict d = losses(f, batch.scans);
  const at::Tensor g = f.mix.gates.detach().mean(0);
  for (size_t i = 0; i < cfg_.nets.size(); ++i) d["gate_" + cfg_.nets[i].name] = g[static_cast<int64_t>(i)].to(torch::kDouble);
  return d;
}

std::vector<ParamGroupConfig> SmsTask::param_groups(const OptimizerConfig& cfg) const {
  std::vector<ParamGroupConfig> groups = cfg.groups;
  for (const auto& net : cfg_.nets) {
    const std::string base = net.name + ".backbone.";
    for (const auto& h : head_prefixes(net.backbone.value("type", ""))) {
      ParamGroupConfig g;
      g.prefix = base + h;  // heads: "other parameters", the optimizer's lr
      groups.push_back(g);
    }
    ParamGroupConfig trunk;
    trunk.prefix = base;
    trunk.lr = cfg_.backbone_lr;
    groups.push_back(trunk);
  }
  return groups;
}

analysis::ExpertLoading SmsTask::make_class_loading() const {
  std::vector<std::string> names = class_names();
  names.resize(static_cast<size_t>(num_classes_));
  for (size_t c = 0; c < names.size(); ++c)
    if (names[c].empty()) names[c] = std::to_string(c);
  return analysis::ExpertLoading("class", names, cfg_.net_names());
}

SmsEval SmsTask::evaluate(SmsModelImpl& model, const DataSource& source, analysis::ExpertLoading* by_class,
                          int64_t max_scans) const {
  SmsEval e;
  e.fused = metrics::ConfusionMatrix(num_classes_);
  for (size_t i = 0; i < cfg_.nets.size(); ++i) e.nets.emplace_back(num_classes_);
  for_each_eval_scan(model, source, max_scans, [&](const data::Batch& one) {
    const SmsForward f = forward(model, one);
    // The prediction is the fused logits' argmax (noise off in eval).
    e.fused.update(f.mix.fused.argmax(1), one.labels);
    for (size_t k = 0; k < f.point_logits.size(); ++k) e.nets[k].update(f.point_logits[k].argmax(1), one.labels);
    if (by_class) by_class->add(f.mix.gates, one.labels);
    ++e.scans;
  });
  return e;
}

std::optional<nlohmann::json> evaluate_on_val(SmsTask& task, Trainer& t, const std::string& when) {
  SmsModelImpl& m = as_sms(t.model());
  analysis::ExpertLoading by_class = task.make_class_loading();
  const SmsEval e = task.evaluate(m, *task.val_data(), &by_class);
  const nlohmann::json j = write_eval_record(t, e.to_json(task.class_names(), task.config().net_names()), when, "sms");
  if (when == "end")
    analysis::write_loading(by_class, (std::filesystem::path(t.options().work_dir) / "loadings").string(), "sms_class",
                            "SMS expert loadings by class (eval gates on data.val)");
  std::string nets;
  for (const auto& [name, v] : j["nets"].items()) {
    char b[64];
    std::snprintf(b, sizeof b, " %s %.2f", name.c_str(), v["miou"].get<double>());
    nets += b;
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f", j["miou"].get<double>());
  t.log("eval (" + when + ", step " + std::to_string(t.step()) + ") on " + std::to_string(e.scans) + " scans: fused mIoU " +
        buf + " (nets:" + nets + ")");
  return j;
}

}  // namespace limoe::stages

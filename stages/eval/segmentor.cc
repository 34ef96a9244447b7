// load_segmentor: checkpoint -> stage detection -> typed config -> model -> weights -> logits.
#include "stages/eval/segmentor.h"

#include <filesystem>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "stages/engine/checkpoint.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"
#include "stages/engine/trainer.h"
#include "limoe/io/strings.h"

namespace limoe::stages {
namespace {
namespace fs = std::filesystem;

// The stage that wrote a config. The resolved config does not name its subcommand, so the stage
// is read from its keys: "model.nets" + "model.use" is SMS, "model.backbone" a single-view
// segmentation run whose section ("probe" / "finetune") tells the mode. A segmentation config
// without either section is told apart by what trained: a probe's optimizer holds the head only
// (2 tensors), a fine-tune's holds the backbone too.
std::string detect_stage(const nlohmann::json& cfg, const Checkpoint& ckpt, const std::string& path) {
  // Checkpoints name their stage (extra.stage); older ones are told apart by their config below.
  if (ckpt.extra.contains("stage") && ckpt.extra["stage"].is_string()) {
    const std::string stage = ckpt.extra["stage"].get<std::string>();
    if (stage == "probe" || stage == "finetune" || stage == "sms") return stage;
    if (stage == "convert") {
      if (cfg.contains("model") && cfg["model"].value("head", std::string()) == "backbone") return stage;
      throw std::runtime_error(path + ": an imported backbone without a classifier (convert of a stage-1 "
                               "checkpoint) gives features, not classes; use it as init_from");
    }
    throw std::runtime_error(path + ": a " + stage + " checkpoint gives features, not classes; evaluate a probe, "
                             "finetune, sms or converted segmentor checkpoint");
  }
  const auto model = cfg.find("model");
  if (model == cfg.end() || !model->is_object())
    throw std::runtime_error(path + ": the checkpoint's config has no \"model\" object; not a segmentor checkpoint");
  for (const char* other : {"pretrain", "pretrain_2d", "cml"})
    if (cfg.contains(other))
      throw std::runtime_error(path + ": a " + std::string(other) +
                               " checkpoint gives features, not classes; evaluate a probe, finetune or sms "
                               "checkpoint");
  if (model->contains("nets") && model->contains("use")) return "sms";
  if (model->contains("experts") || model->contains("student"))
    throw std::runtime_error(path + ": a cml checkpoint gives features, not classes; evaluate a probe, finetune or "
                             "sms checkpoint");
  if (!model->contains("backbone"))
    throw std::runtime_error(path + ": the config's \"model\" has neither \"backbone\" (probe/finetune) nor "
                             "\"nets\" (sms); unknown stage");
  if (cfg.contains("probe")) return "probe";
  if (cfg.contains("finetune")) return "finetune";
  int64_t trained = 0;
  if (ckpt.extra.contains("param_groups") && ckpt.extra["param_groups"].is_array())
    for (const auto& g : ckpt.extra["param_groups"]) trained += g.value("parameters", int64_t{0});
  return trained == 2 ? "probe" : "finetune";
}

const at::Tensor* find_tensor(const StateDict& state, const std::string& name) {
  for (const auto& [k, v] : state)
    if (k == name) return &v;
  return nullptr;
}

// C as the stored weights say it (the head's rows); 0 when no head tensor tells.
int64_t classes_in_state(const StateDict& state, const std::string& stage) {
  if (stage != "sms") {
    const at::Tensor* w = find_tensor(state, "head.weight");
    return w && w->dim() == 2 ? w->size(0) : 0;
  }
  if (const at::Tensor* w = find_tensor(state, "moe.fusion.weight"); w && w->dim() == 2) return w->size(0);
  for (const auto& [k, v] : state)
    if (io::ends_with(k, ".backbone.head.weight") && v.dim() == 2) return v.size(0);
  return 0;
}

std::shared_ptr<const data::LabelMap> try_load_map(const std::string& name) {
  try {
    return std::make_shared<const data::LabelMap>(data::LabelMap::load(name));
  } catch (const std::exception&) {
    return nullptr;
  }
}

// Runs `f`; an error that does not name the checkpoint (e.g. a backbone option the registry
// rejects) gets its path in front.
template <typename F>
auto with_path(const std::string& path, F f) -> decltype(f()) {
  try {
    return f();
  } catch (const std::exception& e) {
    const std::string what = e.what();
    if (what.find(path) != std::string::npos) throw;
    throw std::runtime_error(path + ": building the model of the stored config: " + what);
  }
}

}  // namespace

std::shared_ptr<const data::LabelMap> find_label_map(const data::DatasetSpec& spec) {
  if (!spec.label_map.empty()) return try_load_map(spec.label_map);
  const fs::path root(spec.root);
  const fs::path manifest = root / data::kDatasetManifest;
  if (fs::exists(manifest)) {
    try {
      const auto j = nlohmann::json::parse(io::read_file(manifest.string()));
      if (j.is_object() && j.contains("label_map") && j["label_map"].is_string())
        return try_load_map(j["label_map"].get<std::string>());
    } catch (const std::exception&) {
      // An unreadable manifest: fall through to the layout's default.
    }
  }
  std::string layout = spec.layout;
  if (layout == "auto" && fs::is_directory(root)) {
    if (fs::is_directory(root / "sequences")) layout = "kitti";
    else
      for (const auto& e : fs::directory_iterator(root))
        if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) layout = "nuscenes";
  }
  if (layout == "kitti") return try_load_map("semantickitti");
  if (layout == "nuscenes") return try_load_map("nuscenes");
  return nullptr;
}

int64_t trained_sweeps(const LoadedSegmentor& model) {
  const nlohmann::json& c = model.config;
  if (!c.contains("data") || !c["data"].is_object() || !c["data"].contains("train")) return 0;
  const nlohmann::json& t = c["data"]["train"];
  return t.is_object() && t.contains("sweeps") && t["sweeps"].is_number_integer() ? t["sweeps"].get<int64_t>() : 0;
}

LoadedSegmentor load_segmentor(const std::string& checkpoint_path) {
  std::string path = checkpoint_path;
  if (fs::is_directory(path)) {
    const fs::path last = fs::path(path) / "checkpoints" / "last.ckpt";
    if (!fs::exists(last)) throw std::runtime_error(path + ": a folder without checkpoints/last.ckpt");
    path = last.string();
  }
  if (!fs::exists(path)) throw std::runtime_error(path + ": checkpoint file not found");
  const Checkpoint ckpt = load_checkpoint(path);  // names the file when truncated or corrupt

  LoadedSegmentor s;
  s.path = path;
  s.step = ckpt.step;
  try {
    s.config = nlohmann::json::parse(ckpt.config);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path + ": the stored config is not valid JSON: " + e.what());
  }
  if (!s.config.is_object()) throw std::runtime_error(path + ": the stored config is not a JSON object");
  s.stage = detect_stage(s.config, ckpt, path);

  const std::string source = path + " (stored config)";
  const int64_t state_classes = s.stage == "convert" ? 0 : classes_in_state(ckpt.model, s.stage);
  // Reads the whole config strictly (as the stage did) so a config that no longer parses is
  // reported here, with its key path, rather than as a shape mismatch later.
  config::ConfigObject root(s.config, "", source);
  EngineConfig::read(root);
  int64_t config_classes = 0, explicit_classes = 0;
  DataSourceConfig train_data;
  if (s.stage == "sms") {
    SmsConfig cfg = SmsConfig::read(root);
    root.finish();
    config_classes = explicit_classes = cfg.num_classes;
    train_data = cfg.train_data;
    s.net_names = cfg.net_names();
    s.label_map = find_label_map(train_data.spec);
    if (config_classes <= 0 && s.label_map) config_classes = s.label_map->num_classes();
    s.num_classes = state_classes > 0 ? state_classes : config_classes;
    if (s.num_classes <= 0)
      throw std::runtime_error(path + ": cannot tell the number of classes (no head weights, no label map found)");
    auto model = with_path(path, [&] { return std::make_shared<SmsModelImpl>(cfg, s.num_classes, false); });
    load_module_state(*model, ckpt.model, path);
    model->eval();
    s.model = model;
    s.all_logits = [model](const backbones::BackboneInput& in) {
      torch::NoGradGuard no_grad;
      model->eval();  // eval mode: the MoE draws no noise (unless the config asked for noise_in_eval)
      std::vector<at::Tensor> out;
      for (auto& net : model->nets) {
        backbones::BackboneOutput o = net->forward(in);
        if (!o.logits.defined()) throw std::runtime_error("sms segmentor: a net gave no point logits");
        out.push_back(o.logits);
      }
      out.push_back(model->moe->forward(out).fused);
      return out;
    };
    s.logits = [all = s.all_logits](const backbones::BackboneInput& in) { return all(in).back(); };
  } else if (s.stage == "convert") {
    // An upstream segmentor imported by `convert`: the backbone's own classifier with upstream's
    // row count (it may include the ignore class: logits() keeps the label map's classes).
    root.get<std::string>("description", "");
    auto model_cfg = root.object("model");
    const nlohmann::json backbone = model_cfg.raw("backbone");
    const int64_t rows = model_cfg.get<int64_t>("num_classes", 0);
    model_cfg.get<std::string>("head", "backbone");
    model_cfg.finish();
    auto conv = root.object("convert");
    const std::string map_name = conv.get<std::string>("label_map", "");
    for (const char* k : {"format", "dataset", "source", "model_config"}) conv.get<std::string>(k, "");
    conv.get<int64_t>("head_rows", 0);
    if (conv.has("upstream_classes")) conv.raw("upstream_classes");
    conv.finish();
    root.finish();
    if (rows <= 0) throw std::runtime_error(path + ": model.num_classes of an imported segmentor must be > 0");
    s.label_map = map_name.empty() ? nullptr : try_load_map(map_name);
    s.head_rows = rows;
    s.num_classes = s.label_map && s.label_map->num_classes() <= rows ? s.label_map->num_classes() : rows;
    explicit_classes = config_classes = 0;
    auto model = with_path(path, [&] {
      return std::make_shared<SegmentationModelImpl>(backbone, rows, SegmentationHead::kBackbone);
    });
    load_module_state(*model, ckpt.model, path);
    model->eval();
    s.net_names = {model->backbone->type_name()};
    s.model = model;
    const int64_t keep = s.num_classes;
    s.logits = [model, keep, rows](const backbones::BackboneInput& in) {
      torch::NoGradGuard no_grad;
      model->eval();
      at::Tensor l = model->logits(in);
      return keep < rows ? l.slice(1, 0, keep).contiguous() : l;
    };
  } else {
    const SegmentationMode mode = s.stage == "probe" ? SegmentationMode::kLinearProbe : SegmentationMode::kFinetune;
    SegmentationConfig cfg = SegmentationConfig::read(root, mode);
    root.finish();
    config_classes = explicit_classes = cfg.num_classes;
    train_data = cfg.train_data;
    s.label_map = find_label_map(train_data.spec);
    if (config_classes <= 0 && s.label_map) config_classes = s.label_map->num_classes();
    s.num_classes = state_classes > 0 ? state_classes : config_classes;
    if (s.num_classes <= 0)
      throw std::runtime_error(path + ": cannot tell the number of classes (no head.weight, no label map found)");
    auto model = with_path(path, [&] { return std::make_shared<SegmentationModelImpl>(cfg.backbone, s.num_classes); });
    load_module_state(*model, ckpt.model, path);
    model->eval();
    s.net_names = {model->backbone->type_name()};
    s.model = model;
    s.logits = [model](const backbones::BackboneInput& in) {
      torch::NoGradGuard no_grad;
      model->eval();
      return model->head->forward(model->backbone->forward(in).point_feats);
    };
  }
  if (explicit_classes > 0 && state_classes > 0 && explicit_classes != state_classes)
    throw std::runtime_error(path + ": the stored weights predict " + std::to_string(state_classes) +
                             " classes but the config's model.num_classes is " + std::to_string(explicit_classes));
  if (s.label_map && s.label_map->num_classes() == s.num_classes) {
    s.class_names = s.label_map->class_names;
  } else {
    s.label_map = nullptr;  // a map of another size would mislabel every class
    for (int64_t c = 0; c < s.num_classes; ++c) s.class_names.push_back("class_" + std::to_string(c));
  }
  return s;
}

}  // namespace limoe::stages

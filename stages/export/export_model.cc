// Scripted modules from native models: generate the forward source (stages/export/script_nets.h),
// define it with the ops resolver, attach the metadata; atomic save.
#include "stages/export/export_model.h"

#include <torch/torch.h>

#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "backbones/frnet.h"
#include "limoe/io/atomic_file.h"
#include "backbones/minkunet.h"
#include "backbones/spvcnn.h"
#include "ops/version.h"
#include "stages/export/script_nets.h"
#include "stages/export/script_writer.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"

namespace limoe::stages {
namespace {

namespace bb = limoe::backbones;
namespace fs = std::filesystem;

// Restores a module's training flag on scope exit (export runs the eval-mode graph).
class EvalScope {
 public:
  explicit EvalScope(torch::nn::Module& m) : m_(m), was_training_(m.is_training()) { m_.eval(); }
  ~EvalScope() { m_.train(was_training_); }
  EvalScope(const EvalScope&) = delete;
  EvalScope& operator=(const EvalScope&) = delete;

 private:
  torch::nn::Module& m_;
  bool was_training_;
};

nlohmann::json view_settings(bb::Backbone& net) {
  auto voxel = [](const bb::VoxelViewOptions& v) {
    return nlohmann::json{{"type", v.type}, {"size", {v.size[0], v.size[1], v.size[2]}}, {"feature", v.feature}};
  };
  if (auto* m = dynamic_cast<bb::SPVCNNImpl*>(&net))
    return {{"view", "voxel+point"}, {"voxel", voxel(m->options.unet().voxel())},
            {"point_branch", m->options.point_branch()}};
  if (auto* m = dynamic_cast<bb::MinkUNetImpl*>(&net)) return {{"view", "voxel"}, {"voxel", voxel(m->options.voxel())}};
  if (auto* m = dynamic_cast<bb::FRNetImpl*>(&net)) {
    const auto& r = m->options.range();
    return {{"view", "range"},
            {"range", {{"height", r.height}, {"width", r.width}, {"fov_up", r.fov_up}, {"fov_down", r.fov_down}}}};
  }
  return {{"view", "unknown"}};
}

nlohmann::json net_entry(const std::string& name, bb::Backbone& net) {
  nlohmann::json j = view_settings(net);
  j["name"] = name;
  j["type"] = net.type_name();
  j["feature_dim"] = net.feature_dim();
  return j;
}

// Defines forward over the written body and attaches the metadata.
torch::jit::Module finish(torch::jit::Module m, ScriptWriter& w, const std::string& out_var, int64_t num_classes,
                          const ExportInfo& info, const std::string& kind, const nlohmann::json& nets) {
  std::vector<std::string> names = info.class_names;
  if (names.empty())
    for (int64_t c = 0; c < num_classes; ++c) names.push_back("class_" + std::to_string(c));
  if (static_cast<int64_t>(names.size()) != num_classes)
    throw std::runtime_error("export: " + std::to_string(names.size()) + " class names for " +
                             std::to_string(num_classes) + " classes");
  nlohmann::json meta;
  meta["format"] = "limoe-torchscript-segmentor/1";
  meta["library_version"] = ops::library_version();
  meta["model"] = kind;
  meta["stage"] = info.stage;
  meta["source"] = info.source;
  meta["num_classes"] = num_classes;
  meta["class_names"] = names;
  meta["nets"] = nets;
  meta["input"] = "points: Tensor[N, 4] float32 (x, y, z, intensity), one scan, N >= 1";
  meta["output"] = "Tensor[N, num_classes] float32 logits in the input's point order";
  meta["config"] = info.config;
  meta["precision"] = info.precision;

  auto resolver = make_ops_resolver();
  const std::string source = "def forward(self, points: Tensor) -> Tensor:\n" + w.body(1) + "    return " + out_var + "\n";
  try {
    m.define(script_helper_methods(), resolver);
    m.define(source, resolver);
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("export: the generated TorchScript does not compile: ") + e.what());
  }
  m.register_attribute("num_classes", c10::IntType::get(), num_classes);
  c10::List<std::string> list;
  for (const auto& n : names) list.push_back(n);
  m.register_attribute("class_names", c10::ListType::ofStrings(), list);
  m.register_attribute("library_version", c10::StringType::get(), ops::library_version());
  m.register_attribute("limoe_metadata", c10::StringType::get(), meta.dump());
  m.eval();
  return m;
}

torch::jit::Module new_module(const std::string& cls) {
  return torch::jit::Module(c10::QualifiedName("__torch__.limoe.export." + cls));
}

}  // namespace

torch::jit::Module script_segmentation_model(SegmentationModelImpl& model, const ExportInfo& info) {
  EvalScope eval(model);
  torch::NoGradGuard no_grad;
  if (!model.backbone || !model.head) throw std::runtime_error("export: the segmentation model has no backbone or head");
  torch::jit::Module m = new_module("SegmentationModel");
  ScriptWriter w(m);
  w.set_mixed_precision(info.precision == "bf16");
  emit_input_checks(w);
  ScriptedNet net = emit_backbone(w, *model.backbone, "backbone", false);
  const std::string logits = emit_linear(w, *model.head, net.point_feats, "head");
  const int64_t c = model.head->options.out_features();
  return finish(m, w, logits, c, info, "single_view", nlohmann::json::array({net_entry("backbone", *model.backbone)}));
}

torch::jit::Module script_sms_model(SmsModelImpl& model, const ExportInfo& info) {
  EvalScope eval(model);
  torch::NoGradGuard no_grad;
  std::vector<std::string> names;
  for (const auto& item : model.named_children())
    if (item.key() != "moe") names.push_back(item.key());
  if (names.size() != model.nets.size() || !model.moe)
    throw std::runtime_error("export: the SMS model's nets do not match its children");
  torch::jit::Module m = new_module("SmsModel");
  ScriptWriter w(m);
  w.set_mixed_precision(info.precision == "bf16");
  emit_input_checks(w);
  std::vector<std::string> experts;
  nlohmann::json nets = nlohmann::json::array();
  for (size_t i = 0; i < names.size(); ++i) {
    experts.push_back(emit_backbone(w, *model.nets[i], names[i] + ".backbone", true).logits);
    nets.push_back(net_entry(names[i], *model.nets[i]));
  }
  const std::string fused = emit_moe(w, *model.moe, experts, "moe");
  nlohmann::json j = nets;
  return finish(m, w, fused, model.moe->options().dim(), info, "sms", j);
}

torch::jit::Module script_backbone_logits(backbones::Backbone& net, const ExportInfo& info) {
  EvalScope eval(net);
  torch::NoGradGuard no_grad;
  if (net.num_classes() <= 0) throw std::runtime_error("export: the " + net.type_name() + " has no head (num_classes = 0)");
  torch::jit::Module m = new_module("Backbone");
  ScriptWriter w(m);
  w.set_mixed_precision(info.precision == "bf16");
  emit_input_checks(w);
  ScriptedNet s = emit_backbone(w, net, "backbone", true);
  return finish(m, w, s.logits, net.num_classes(), info, "backbone", nlohmann::json::array({net_entry("backbone", net)}));
}

nlohmann::json export_metadata(const torch::jit::Module& module) {
  if (!module.hasattr("limoe_metadata"))
    throw std::runtime_error("export: the module has no limoe_metadata attribute (not a LiMoE export)");
  return nlohmann::json::parse(module.attr("limoe_metadata").toStringRef());
}

void save_exported(const torch::jit::Module& module, const std::string& out_path) {
  const fs::path out(out_path);
  if (out.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(out.parent_path(), ec);
    if (ec) throw std::runtime_error(out_path + ": cannot create the folder: " + ec.message());
  }
  // Serialised in memory first, then written by the atomic writer: a full disk or a size limit
  // fails there with the OS's reason and leaves no temporary file (LibTorch's own file writer
  // can abort the process when a write fails inside it).
  torch::jit::ExtraFilesMap extra{{kExportMetadataFile, export_metadata(module).dump(2)}};
  std::ostringstream buffer;
  try {
    module.save(buffer, extra);
  } catch (const std::exception& e) {
    throw std::runtime_error(out_path + ": cannot serialise the exported model: " + e.what());
  }
  const std::string bytes = buffer.str();
  buffer.str(std::string());
  io::write_file_atomically(out_path, [&](std::ostream& os) { os.write(bytes.data(), static_cast<std::streamsize>(bytes.size())); });
}

}  // namespace limoe::stages

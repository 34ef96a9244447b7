// PartConfig / read_parts, EmbeddingNet and head_prefixes.
#include "stages/common/expert_net.h"

#include <set>
#include <stdexcept>

#include "backbones/registry.h"

namespace limoe::stages {

PartConfig PartConfig::read(config::ConfigObject obj, const std::string& name, bool with_loss) {
  PartConfig p;
  p.name = name;
  p.backbone = obj.raw("backbone");
  if (!p.backbone.is_object()) obj.fail("backbone", "expected a backbone object {\"type\": ...}");
  if (obj.has("init_from") && !obj.raw("init_from").is_null()) p.init_from = InitFromConfig::read(obj.object("init_from"));
  if (with_loss) {
    p.loss = obj.get<std::string>("loss", default_loss_kind(name, p.backbone));
    if (p.loss != "range" && p.loss != "voxel" && p.loss != "point")
      obj.fail("loss", "must be range, voxel or point, got \"" + p.loss + "\"");
  }
  obj.finish();
  return p;
}

std::string default_loss_kind(const std::string& name, const nlohmann::json& backbone) {
  if (name == "range" || name == "voxel" || name == "point") return name;
  const std::string type = backbone.value("type", "");
  if (type == "frnet") return "range";
  if (type == "spvcnn34") return "point";
  return "voxel";
}

std::vector<PartConfig> read_parts(config::ConfigObject& model, const std::string& key, const std::string& use_key,
                                   bool with_loss, size_t min_parts, size_t max_parts) {
  auto defs = model.object(key);
  const nlohmann::json& all = model.raw(key);
  if (!all.is_object()) model.fail(key, "expected an object of named nets");
  std::vector<std::string> use;
  if (model.has(use_key)) {
    use = model.require<std::vector<std::string>>(use_key);
  } else {
    for (auto it = all.begin(); it != all.end(); ++it) use.push_back(it.key());
    // Without an explicit list, the canonical column order range, voxel, point when those are the names.
    std::vector<std::string> canonical;
    for (const char* n : {"range", "voxel", "point"})
      if (all.contains(n)) canonical.push_back(n);
    if (canonical.size() == use.size()) use = canonical;
  }
  if (use.size() < min_parts || use.size() > max_parts)
    model.fail(use_key, "needs " + std::to_string(min_parts) + " to " + std::to_string(max_parts) + " nets, got " +
                            std::to_string(use.size()));
  std::set<std::string> seen;
  std::vector<PartConfig> parts;
  for (const auto& name : use) {
    if (!seen.insert(name).second) model.fail(use_key, "lists \"" + name + "\" twice");
    if (!all.contains(name)) {
      std::string defined;
      for (auto it = all.begin(); it != all.end(); ++it) defined += (defined.empty() ? "" : ", ") + it.key();
      model.fail(use_key, "\"" + name + "\" is not defined in " + model.key_path(key) + " (defined there: " +
                              (defined.empty() ? std::string("none") : defined) + ")");
    }
    parts.push_back(PartConfig::read(defs.object(name), name, with_loss));
  }
  // Unused definitions are only carried along (an ablation picks a subset of its base).
  for (auto it = all.begin(); it != all.end(); ++it) defs.raw(it.key());
  defs.finish();
  return parts;
}

std::string load_part(torch::nn::Module& module, const InitFromConfig& cfg, const std::string& what) {
  try {
    return init_from(module, cfg).summary();
  } catch (const std::exception& e) {
    throw std::runtime_error(what + ".init_from: " + e.what());
  }
}

EmbeddingNetImpl::EmbeddingNetImpl(const nlohmann::json& backbone_cfg, int64_t dim, const std::string& json_path) {
  backbone = register_module("backbone", backbones::build_backbone(backbone_cfg, json_path + ".backbone"));
  head_3d = register_module("head_3d", Head3d(backbone->feature_dim(), dim));
}

ExpertRows EmbeddingNetImpl::forward(const backbones::BackboneInput& input) {
  const backbones::BackboneOutput out = backbone->forward(input);
  ExpertRows r;
  if (out.voxel_feats.defined() && out.point_to_voxel.defined()) {
    // One embedding per voxel as stage 1 trains it; the head is row-wise, so heading the voxels and
    // gathering is the same as gathering first, and cheaper.
    r.feats = head_3d->forward(out.voxel_feats);
    r.point_rows = out.point_to_voxel;
  } else {
    TORCH_CHECK(out.point_feats.defined(), "EmbeddingNet: backbone ", backbone->type_name(), " gave no point_feats");
    r.feats = head_3d->forward(out.point_feats);
  }
  return r;
}

std::vector<std::string> head_prefixes(const std::string& type) {
  if (type == "frnet") return {"decode_head.", "frustum_heads."};
  return {"head."};
}

}  // namespace limoe::stages

// import_checkpoint / export_checkpoint: read, pick the variant, build our net, rename and
// re-lay every tensor, check both sides are used up, write atomically.
#include "stages/convert/convert.h"

#include <torch/torch.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/pth/pth_file.h"
#include "limoe/io/resources.h"
#include "stages/convert/upstream_format.h"
#include "backbones/registry.h"
#include "stages/common/heads.h"
#include "stages/engine/checkpoint.h"
#include "stages/probe/segmentation_task.h"

namespace limoe::stages::convert {
namespace {
namespace fs = std::filesystem;

// PyTorch's state_dict order: a module's own parameters, its own buffers, then its children in
// registration order (our module_state lists all parameters before all buffers).
void collect_in_module_order(const torch::nn::Module& m, const std::string& prefix, StateDict& out) {
  for (const auto& p : m.named_parameters(false)) out.emplace_back(prefix + p.key(), p.value().detach());
  for (const auto& b : m.named_buffers(false)) out.emplace_back(prefix + b.key(), b.value().detach());
  for (const auto& c : m.named_children()) collect_in_module_order(*c.value(), prefix + c.key() + ".", out);
}

StateDict module_order(const torch::nn::Module& m) {
  StateDict out;
  collect_in_module_order(m, "", out);
  return out;
}

void check_output(const ConvertOptions& o) {
  if (o.output.empty()) throw std::invalid_argument("convert: --out is required");
  std::error_code ec;
  if (fs::exists(o.input) && fs::exists(o.output) && fs::equivalent(o.input, o.output, ec))
    throw std::invalid_argument("convert: --out " + o.output + " is the input file; choose another path");
  if (fs::exists(o.output) && !o.force)
    throw std::invalid_argument("convert: --out " + o.output + " exists; pass --force to replace it");
  if (fs::is_directory(o.output)) throw std::invalid_argument("convert: --out " + o.output + " is a folder");
}

std::string model_config_path(const std::string& file) {
  return io::find_resource_file(io::resource_dirs("_base_/models/upstream", "LIMOE_UPSTREAM_CONFIG_DIR"), {file},
                                "upstream model config " + file);
}

const at::Tensor* find(const io::pth::StateDict& sd, const std::string& key) {
  for (const auto& [k, v] : sd)
    if (k == key) return &v;
  return nullptr;
}

std::string first_keys(const io::pth::StateDict& sd, size_t n = 3) {
  std::string s;
  for (size_t i = 0; i < sd.size() && i < n; ++i) s += (i ? ", " : "") + sd[i].first;
  return s.empty() ? "none" : s + (sd.size() > n ? ", ..." : "");
}

bool ignored(const UpstreamFormat& f, const std::string& key) {
  for (const auto& r : f.ignored_upstream)
    if (std::regex_match(key, r)) return true;
  return false;
}

// The state dict with DDP's "module." removed and, when the expected keys are not there, the
// first accepted prefix that makes them appear.
io::pth::StateDict normalise_keys(const UpstreamFormat& f, io::pth::StateDict sd, const std::string& probe_key) {
  sd = io::pth::strip_prefix(sd, "module.");
  if (probe_key.empty() || find(sd, probe_key)) return sd;
  for (const auto& p : f.accepted_prefixes) {
    io::pth::StateDict s = io::pth::strip_prefix(sd, p);
    if (find(s, probe_key)) return s;
  }
  return sd;
}

const FormatVariant& pick_variant(const UpstreamFormat& f, const io::pth::StateDict& sd, const ConvertOptions& o) {
  if (f.head_key.empty()) {
    for (const auto& v : f.variants)
      if ((o.dataset.empty() || v.dataset == o.dataset) && (v.requires_key.empty() || find(sd, v.requires_key)))
        return v;
    throw std::runtime_error(o.input + ": no " + f.name + " variant fits" +
                             (o.dataset.empty() ? std::string() : " --dataset " + o.dataset) + " (first keys: " +
                             first_keys(sd) + ")");
  }
  const at::Tensor* head = find(sd, f.head_key);
  if (!head)
    throw std::runtime_error(o.input + ": no key " + f.head_key + ", so this is not a " + f.name +
                             " checkpoint (its first keys: " + first_keys(sd) + ")");
  const int64_t rows = head->dim() >= 1 ? head->size(0) : -1;
  std::string known;
  for (const auto& v : f.variants) {
    if (v.head_rows == rows && (o.dataset.empty() || o.dataset == v.dataset)) return v;
    known += (known.empty() ? "" : ", ") + v.dataset + " " + std::to_string(v.head_rows);
  }
  throw std::runtime_error(o.input + ": " + f.head_key + " has " + std::to_string(rows) + " rows" +
                           (o.dataset.empty() ? "" : " for --dataset " + o.dataset) + "; " + f.name +
                           " heads have (dataset rows): " + known);
}

// A stage-1 net as our pretrain stage holds it: "backbone." and the 3D projection "head_3d.".
struct Stage1WeightsImpl : torch::nn::Module {
  Stage1WeightsImpl(const nlohmann::json& backbone_cfg, int64_t embed_dim) {
    backbone = register_module("backbone", backbones::build_backbone(backbone_cfg, "model.backbone"));
    if (embed_dim > 0) head_3d = register_module("head_3d", Head3d(backbone->feature_dim(), embed_dim));
  }
  std::shared_ptr<backbones::Backbone> backbone;
  Head3d head_3d{nullptr};
};

// Upstream keys in upstream's order: grouped by f.upstream_order (each group in `keys`' order).
std::vector<std::string> in_upstream_order(const UpstreamFormat& f, const std::vector<std::string>& keys) {
  if (f.upstream_order.empty()) return keys;
  std::vector<std::vector<std::string>> groups(f.upstream_order.size() + 1);
  for (const auto& k : keys) {
    size_t g = f.upstream_order.size();
    for (size_t i = 0; i < f.upstream_order.size(); ++i)
      if (k.rfind(f.upstream_order[i], 0) == 0) {
        g = i;
        break;
      }
    groups[g].push_back(k);
  }
  std::vector<std::string> out;
  for (const auto& g : groups) out.insert(out.end(), g.begin(), g.end());
  return out;
}

}  // namespace

nlohmann::json import_checkpoint(const ConvertOptions& o) {
  const UpstreamFormat& f = find_format(o.format);
  check_output(o);
  if (!fs::is_regular_file(o.input)) throw std::runtime_error(o.input + ": no such file");
  const io::pth::PthFile file = io::pth::read_pth(o.input);
  io::pth::StateDict sd = io::pth::find_state_dict(file.root, o.input);
  sd = normalise_keys(f, std::move(sd), f.probe_key.empty() ? f.head_key : f.probe_key);
  const FormatVariant& variant = pick_variant(f, sd, o);

  // Our model of that variant.
  const std::string cfg_path = model_config_path(variant.model_config);
  nlohmann::json cfg = config::resolve_config(cfg_path, {});
  nlohmann::json& model_cfg = cfg["model"];
  std::shared_ptr<torch::nn::Module> model;
  if (f.backbone_only) {
    const at::Tensor* head = find(sd, "head_3d.conv_seg.weight");
    model = std::make_shared<Stage1WeightsImpl>(model_cfg["backbone"], head && head->dim() == 2 ? head->size(0) : 0);
  } else {
    model_cfg["num_classes"] = variant.head_rows;
    model = std::make_shared<SegmentationModelImpl>(model_cfg["backbone"], variant.head_rows, SegmentationHead::kBackbone);
  }
  const StateDict ours = module_order(*model);

  std::map<std::string, at::Tensor> converted;
  std::set<std::string> used;
  for (const auto& [key, target] : ours) {
    const MappedKey m = map_key(f.rules, key);
    if (m.upstream.empty())
      throw std::logic_error(f.name + ": no naming rule for our key " + key + " (formats.cc)");
    const at::Tensor* up = find(sd, m.upstream);
    if (!up)
      throw std::runtime_error(o.input + ": missing key " + m.upstream + " (expected shape " +
                               shape_text(target.sizes()) + " for our " + key + "); not a " + f.name + " " +
                               variant.dataset + " checkpoint? Its first keys: " + first_keys(sd));
    if (up->scalar_type() != target.scalar_type() &&
        !(at::isFloatingType(up->scalar_type()) && at::isFloatingType(target.scalar_type())))
      throw std::runtime_error(o.input + ": " + m.upstream + " is " + std::string(c10::toString(up->scalar_type())) +
                               ", our " + key + " is " + std::string(c10::toString(target.scalar_type())));
    at::Tensor t;
    try {
      t = to_ours(*up, m.layout, target.sizes(), m.upstream);
    } catch (const std::exception& e) {
      throw std::runtime_error(o.input + ": " + e.what() + " (our " + key + "); not a " + f.name + " " +
                               variant.dataset + " checkpoint?");
    }
    converted[key] = t.to(target.scalar_type()).clone();
    used.insert(m.upstream);
  }
  std::vector<std::string> unexpected, skipped, upstream_order;
  for (const auto& [k, v] : sd) {
    if (used.count(k)) {
      upstream_order.push_back(k);
      continue;
    }
    if (ignored(f, k)) skipped.push_back(k);
    else unexpected.push_back(k);
  }
  if (!unexpected.empty()) {
    std::string list;
    for (size_t i = 0; i < unexpected.size() && i < 5; ++i) list += (i ? ", " : "") + unexpected[i];
    throw std::runtime_error(o.input + ": " + std::to_string(unexpected.size()) + " key(s) that " + f.name + " " +
                             variant.dataset + " does not have: " + list + (unexpected.size() > 5 ? ", ..." : "") +
                             " (another net or format?)");
  }

  Checkpoint ck;
  // The state in our own order (parameters then buffers), as every checkpoint holds it.
  for (const auto& [k, v] : module_state(*model)) ck.model.emplace_back(k, converted.at(k));
  nlohmann::json convert_info = {{"format", f.name},
                                 {"dataset", variant.dataset},
                                 {"source", fs::absolute(o.input).string()},
                                 {"label_map", variant.label_map},
                                 {"model_config", variant.model_config},
                                 {"head_rows", f.backbone_only ? 0 : variant.head_rows}};
  const std::vector<std::string> classes = io::pth::dataset_classes(file.root);
  if (!classes.empty()) convert_info["upstream_classes"] = classes;
  cfg["convert"] = convert_info;
  ck.config = cfg.dump();
  ck.extra = {{"stage", "convert"}, {"upstream_keys", upstream_order}, {"upstream_format", f.name}};
  save_checkpoint(o.output, ck);

  return {{"format", f.name}, {"dataset", variant.dataset}, {"tensors", ck.model.size()},
          {"ignored_upstream_keys", skipped}, {"output", o.output}, {"input", o.input}};
}

nlohmann::json export_checkpoint(const ConvertOptions& o) {
  const UpstreamFormat& f = find_format(o.format);
  check_output(o);
  std::string path = o.input;
  if (fs::is_directory(path)) path = (fs::path(path) / "checkpoints" / "last.ckpt").string();
  if (!fs::is_regular_file(path)) throw std::runtime_error(path + ": no such checkpoint file");
  const Checkpoint ck = load_checkpoint(path);
  nlohmann::json cfg;
  try {
    cfg = nlohmann::json::parse(ck.config);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": the stored config is not valid JSON: " + e.what());
  }

  const nlohmann::json* type = nullptr;
  if (cfg.contains("model") && cfg["model"].is_object() && cfg["model"].contains("backbone") &&
      cfg["model"]["backbone"].is_object() && cfg["model"]["backbone"].contains("type"))
    type = &cfg["model"]["backbone"]["type"];
  if (type && type->is_string() &&
      std::find(f.net_types.begin(), f.net_types.end(), type->get<std::string>()) == f.net_types.end())
    throw std::runtime_error(path + ": holds a " + type->get<std::string>() + " (model.backbone.type); " + f.name +
                             " is a format for " + f.net_types.front());

  // Each of our tensors under its upstream name; keys of parts upstream does not have (a stage-1
  // image encoder, a 2D head) are left out only where the format says so (no rule).
  std::map<std::string, std::pair<std::string, at::Tensor>> by_ours;
  std::vector<std::string> unmapped;
  for (const auto& [k, v] : ck.model) {
    const MappedKey m = map_key(f.rules, k);
    if (m.upstream.empty()) {
      unmapped.push_back(k);
      continue;
    }
    by_ours[k] = {m.upstream, to_upstream(v, m.layout, k)};
  }
  if (!f.backbone_only && !unmapped.empty())
    throw std::runtime_error(path + ": " + unmapped.front() + " (and " + std::to_string(unmapped.size() - 1) +
                             " more) has no " + f.name + " name; is this a checkpoint of that net?");
  if (by_ours.empty()) throw std::runtime_error(path + ": no tensor of this checkpoint has a " + f.name + " name");

  // Upstream's order: the imported file's when this checkpoint came from one, else PyTorch's
  // module order of our model (the same registration order as upstream's modules).
  io::pth::StateDict out;
  std::set<std::string> placed;
  std::map<std::string, const at::Tensor*> by_upstream;
  for (const auto& [k, p] : by_ours) by_upstream[p.first] = &p.second;
  if (ck.extra.contains("upstream_keys") && ck.extra.value("upstream_format", "") == f.name) {
    for (const auto& k : ck.extra["upstream_keys"]) {
      auto it = by_upstream.find(k.get<std::string>());
      if (it == by_upstream.end()) continue;
      out.emplace_back(it->first, *it->second);
      placed.insert(it->first);
    }
  }
  if (placed.size() != by_upstream.size()) {
    // PyTorch's order from ours: a checkpoint lists all parameters, then all buffers, in module
    // order; put each module's buffers right after its parameters (a stable sort by the module's
    // first appearance) and every module's tensors are where state_dict() would put them.
    std::map<std::string, size_t> first_seen;
    std::vector<std::pair<size_t, std::string>> ranked;
    for (const auto& [k, v] : ck.model) {
      const std::string module = k.substr(0, k.rfind('.') == std::string::npos ? 0 : k.rfind('.'));
      const size_t rank = first_seen.emplace(module, first_seen.size()).first->second;
      ranked.emplace_back(rank, k);
    }
    std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<std::string> order;
    for (const auto& [r, k] : ranked) order.push_back(k);
    std::vector<std::string> upstream_keys;
    std::set<std::string> seen;
    for (const auto& k : order) {
      auto it = by_ours.find(k);
      if (it == by_ours.end() || !seen.insert(it->second.first).second) continue;
      upstream_keys.push_back(it->second.first);
    }
    out.clear();
    for (const auto& k : in_upstream_order(f, upstream_keys)) out.emplace_back(k, *by_upstream.at(k));
  }

  io::pth::PickleValue meta = io::pth::PickleValue::dict();
  meta.set_item(io::pth::PickleValue::string("converted_by"), io::pth::PickleValue::string("limoe-cpp"));
  meta.set_item(io::pth::PickleValue::string("format"), io::pth::PickleValue::string(f.name));
  meta.set_item(io::pth::PickleValue::string("source"), io::pth::PickleValue::string(fs::absolute(path).string()));
  io::pth::write_pth(o.output, out, {{"meta", meta}});
  return {{"format", f.name}, {"tensors", out.size()}, {"left_out", unmapped}, {"output", o.output}, {"input", path}};
}

}  // namespace limoe::stages::convert

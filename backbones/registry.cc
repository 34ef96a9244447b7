// The backbone registry: one line per net, no static self-registration.
#include "backbones/registry.h"

#include <nlohmann/json.hpp>

#include <stdexcept>

#include "backbones/frnet.h"
#include "backbones/minkunet.h"
#include "backbones/spvcnn.h"

namespace limoe::backbones {

namespace {

using Factory = std::shared_ptr<Backbone> (*)(const nlohmann::json&, const std::string&);

struct Entry {
  const char* name;
  const char* base_config;
  Factory make;
};

template <typename Holder, typename Options>
std::shared_ptr<Backbone> make(const nlohmann::json& cfg, const std::string& path) {
  return Holder(Options::from_json(cfg, path)).ptr();
}

const std::vector<Entry>& entries() {
  static const std::vector<Entry> kEntries{
      {"minkunet34", "configs/_base_/models/minkunet34.json", &make<MinkUNet, MinkUNetOptions>},
      {"spvcnn34", "configs/_base_/models/spvcnn34.json", &make<SPVCNN, SPVCNNOptions>},
      {"frnet", "configs/_base_/models/frnet.json", &make<FRNet, FRNetOptions>},
  };
  return kEntries;
}

std::string known_names() {
  std::string s;
  for (const auto& e : entries()) s += (s.empty() ? "" : ", ") + std::string(e.name);
  return s;
}

}  // namespace

std::shared_ptr<Backbone> build_backbone(const nlohmann::json& cfg, const std::string& json_path) {
  if (cfg.is_object() && !cfg.contains("type") && cfg.contains("model")) {
    const nlohmann::json& model = cfg.at("model");
    if (!model.is_object() || !model.contains("backbone"))
      throw std::runtime_error("backbone config: model.backbone: missing");
    return build_backbone(model.at("backbone"), "model.backbone");
  }
  if (!cfg.is_object())
    throw std::runtime_error("backbone config: " + json_path + ": expected an object");
  if (!cfg.contains("type") || !cfg.at("type").is_string())
    throw std::runtime_error("backbone config: " + json_path + ".type: missing (one of " +
                             known_names() + ")");
  const std::string type = cfg.at("type").get<std::string>();
  for (const auto& e : entries())
    if (type == e.name) return e.make(cfg, json_path);
  throw std::runtime_error("backbone config: " + json_path + ".type: unknown backbone \"" + type +
                           "\" (registered: " + known_names() + ")");
}

std::vector<std::string> registered_backbones() {
  std::vector<std::string> names;
  for (const auto& e : entries()) names.emplace_back(e.name);
  return names;
}

std::string base_config_file(const std::string& name) {
  for (const auto& e : entries())
    if (name == e.name) return e.base_config;
  throw std::runtime_error("base_config_file: unknown backbone \"" + name + "\" (registered: " +
                           known_names() + ")");
}

}  // namespace limoe::backbones

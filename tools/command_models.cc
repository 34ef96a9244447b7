// `limoe_train models`: every registered backbone with its parameter count, for the paper-size
// base configs (default), their tiny versions, or every net a given config builds.
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "backbones/registry.h"
#include "limoe/config/config.h"
#include "limoe/io/resources.h"
#include "tools/commands.h"

namespace limoe::tools {
namespace {

namespace fs = std::filesystem;

struct ModelsArgs {
  std::string config;
  std::vector<std::string> overrides;
  bool tiny = false;
  bool json = false;
};

// One net found in a config: where it sits and what it builds.
struct NetRow {
  std::string json_path;  // e.g. "model.backbone", "model.experts.range.backbone"
  std::string source;     // the config file it came from
  nlohmann::json cfg;
};

// The folder that holds configs/: $LIMOE_CONFIG_DIR, the working folder's, the source tree's
// (build tree runs) or the installed share/limoe/configs, in that order (io::resource_dirs).
fs::path configs_dir() {
  const std::vector<fs::path> tried = io::resource_dirs("", "LIMOE_CONFIG_DIR", /*working_dir=*/true);
  for (const auto& d : tried)
    if (fs::is_directory(d / "_base_" / "models")) return d;
  std::string list;
  for (const auto& d : tried) list += "\n  " + (d / "_base_" / "models").string();
  throw std::runtime_error("models: no configs/_base_/models folder found; tried:" + list +
                           "\n(set LIMOE_CONFIG_DIR to the configs folder)");
}

bool is_backbone_object(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("type") || !j.at("type").is_string()) return false;
  const std::string type = j.at("type").get<std::string>();
  for (const auto& name : backbones::registered_backbones())
    if (type == name) return true;
  return false;
}

// Every object of the config that names a registered backbone as its "type", depth first in key
// order: a stage config may hold one net (model.backbone), experts and a student (CML) or several
// nets (SMS).
void collect_nets(const nlohmann::json& j, const std::string& path, const std::string& source,
                  std::vector<NetRow>& out) {
  if (is_backbone_object(j)) {
    out.push_back({path, source, j});
    return;
  }
  if (!j.is_object()) return;
  for (auto it = j.begin(); it != j.end(); ++it)
    collect_nets(it.value(), path.empty() ? it.key() : path + "." + it.key(), source, out);
}

std::vector<NetRow> base_nets(bool tiny) {
  const fs::path dir = configs_dir();
  std::vector<NetRow> rows;
  for (const auto& name : backbones::registered_backbones()) {
    fs::path file = fs::path(backbones::base_config_file(name)).filename();
    if (tiny) file = file.stem().string() + "-tiny.json";
    const fs::path path = dir / "_base_" / "models" / file;
    if (!fs::exists(path)) throw std::runtime_error("models: " + path.string() + ": missing");
    const nlohmann::json cfg = config::load_config(path.string());
    std::vector<NetRow> found;
    collect_nets(cfg, "", path.string(), found);
    if (found.empty()) throw std::runtime_error("models: " + path.string() + ": names no registered backbone");
    rows.insert(rows.end(), found.begin(), found.end());
  }
  return rows;
}

void run_models(const ModelsArgs& a) {
  std::vector<NetRow> rows;
  if (a.config.empty()) {
    if (!a.overrides.empty()) throw std::invalid_argument("models: --set needs --config");
    rows = base_nets(a.tiny);
  } else {
    if (a.tiny) throw std::invalid_argument("models: --tiny lists the base configs; it does not combine with --config");
    const nlohmann::json cfg = config::resolve_config(a.config, a.overrides);
    collect_nets(cfg, "", a.config, rows);
    if (rows.empty())
      throw std::runtime_error("models: " + a.config + ": no object with a registered backbone \"type\" (registered: " +
                               [] {
                                 std::string s;
                                 for (const auto& n : backbones::registered_backbones()) s += (s.empty() ? "" : ", ") + n;
                                 return s;
                               }() + ")");
  }

  nlohmann::json out = nlohmann::json::array();
  for (const auto& r : rows) {
    std::shared_ptr<backbones::Backbone> net;
    try {
      net = backbones::build_backbone(r.cfg, r.json_path);
    } catch (const std::exception& e) {
      throw std::runtime_error(r.source + ": " + e.what());
    }
    out.push_back({{"type", net->type_name()},
                   {"path", r.json_path},
                   {"config", r.source},
                   {"parameters", backbones::count_parameters(*net)},
                   {"feature_dim", net->feature_dim()},
                   {"num_classes", net->num_classes()}});
  }
  if (a.json) {
    std::cout << out.dump(2) << "\n";
    return;
  }
  size_t w_path = 4, w_type = 4;
  for (const auto& r : out) {
    w_path = std::max(w_path, r["path"].get<std::string>().size());
    w_type = std::max(w_type, r["type"].get<std::string>().size());
  }
  std::cout << std::left << std::setw(static_cast<int>(w_type) + 2) << "net" << std::setw(static_cast<int>(w_path) + 2)
            << "config key" << std::right << std::setw(14) << "parameters" << std::setw(10) << "feat dim" << std::setw(9)
            << "classes" << "  config file\n";
  for (const auto& r : out) {
    const int64_t p = r["parameters"].get<int64_t>();
    // Thousands separators by hand: the classic locale has none and others may not exist here.
    std::string digits = std::to_string(p), grouped;
    for (size_t i = 0; i < digits.size(); ++i) {
      if (i > 0 && (digits.size() - i) % 3 == 0) grouped += ',';
      grouped += digits[i];
    }
    std::cout << std::left << std::setw(static_cast<int>(w_type) + 2) << r["type"].get<std::string>()
              << std::setw(static_cast<int>(w_path) + 2) << r["path"].get<std::string>() << std::right << std::setw(14)
              << grouped << std::setw(10) << r["feature_dim"].get<int64_t>() << std::setw(9)
              << r["num_classes"].get<int64_t>() << "  " << r["config"].get<std::string>() << "\n";
  }
}

}  // namespace

void register_models_command(CLI::App& app, GlobalOptions& global) {
  auto args = std::make_shared<ModelsArgs>();
  CLI::App* m = app.add_subcommand(
      "models", "List every registered backbone with its parameter count (paper-size base configs by default)");
  m->add_option("-c,--config", args->config,
                "A config: list every net it builds (model.backbone, CML experts and student, SMS nets)");
  m->add_option("--set", args->overrides, "Override a config value: --set key.path=value (repeatable)");
  m->add_flag("--tiny", args->tiny, "The tiny base configs (configs/_base_/models/*-tiny.json) instead of paper size");
  m->add_flag("--json", args->json, "Print a JSON array instead of the table");
  m->callback([args, &global] { global.action = [args] { run_models(*args); }; });
}

}  // namespace limoe::tools

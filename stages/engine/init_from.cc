// init_from(): prefix maps and strict key accounting for weight transfer between stages.
#include "stages/engine/init_from.h"

#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"
#include "stages/engine/checkpoint_reader.h"
#include "stages/engine/key_list.h"
#include "limoe/io/strings.h"

namespace limoe::stages {

InitFromConfig InitFromConfig::read(config::ConfigObject obj) {
  InitFromConfig c;
  c.path = obj.require<std::string>("path");
  if (c.path.empty()) obj.fail("path", "must not be empty");
  if (obj.has("map")) {
    const auto& m = obj.raw("map");
    if (!m.is_object()) obj.fail("map", std::string("expected an object, got ") + m.type_name());
    for (auto it = m.begin(); it != m.end(); ++it) {
      if (it.value().is_null()) {
        c.map.emplace_back(it.key(), std::nullopt);
      } else if (it.value().is_string()) {
        c.map.emplace_back(it.key(), it.value().get<std::string>());
      } else {
        obj.fail("map", "value of \"" + it.key() + "\" must be a string prefix or null, got " + it.value().dump());
      }
    }
  }
  c.allow_missing = obj.get<std::vector<std::string>>("allow_missing", {});
  c.strict = obj.get<bool>("strict", true);
  obj.finish();
  return c;
}

std::string InitFromReport::summary() const {
  std::ostringstream s;
  s << loaded.size() << " tensors loaded";
  if (!dropped.empty()) s << ", " << dropped.size() << " dropped by the map";
  if (!allowed_missing.empty()) s << ", " << allowed_missing.size() << " left at init (allow_missing)";
  if (!missing.empty()) s << ", missing: " << join_key_list(missing);
  if (!unexpected.empty()) s << ", unexpected: " << join_key_list(unexpected);
  return s.str();
}

StateDict read_model_weights(const std::string& path) {
  if (is_checkpoint_file(path)) return load_checkpoint(path).model;
  // Not ours: it must be a torch archive (torch::save of a module); anything else is an error.
  const std::string bytes = io::read_file(path);
  if (bytes.size() < 4 || bytes[0] != 'P' || bytes[1] != 'K')
    throw std::runtime_error(path + ": neither a LiMoE checkpoint nor a torch archive");
  // Our own bounded reader: LibTorch's would compile the archive's TorchScript source.
  const StateDict out = read_module_archive(bytes.data(), bytes.size(), path);
  if (out.empty()) throw std::runtime_error(path + ": the torch archive holds no tensors");
  return out;
}

InitFromReport init_from(torch::nn::Module& model, const InitFromConfig& cfg) {
  return init_from(model, read_model_weights(cfg.path), cfg);
}

InitFromReport init_from(torch::nn::Module& model, const StateDict& source, const InitFromConfig& cfg) {
  std::map<std::string, torch::Tensor> targets;
  std::vector<std::string> target_order;
  for (const auto& p : model.named_parameters(true)) targets[p.key()] = p.value(), target_order.push_back(p.key());
  for (const auto& b : model.named_buffers(true)) targets[b.key()] = b.value(), target_order.push_back(b.key());

  InitFromReport report;
  std::vector<std::string> mismatched;
  std::vector<std::pair<torch::Tensor, torch::Tensor>> copies;
  std::set<std::string> filled;
  std::map<std::string, std::string> filled_from;
  for (const auto& [key, tensor] : source) {
    std::string name = key;
    if (!cfg.map.empty()) {
      const std::pair<std::string, std::optional<std::string>>* best = nullptr;
      for (const auto& entry : cfg.map)
        if (io::starts_with(key, entry.first) && (!best || entry.first.size() > best->first.size())) best = &entry;
      if (!best) {
        report.unexpected.push_back(key);
        continue;
      }
      if (!best->second) {
        report.dropped.push_back(key);
        continue;
      }
      name = *best->second + key.substr(best->first.size());
    }
    auto it = targets.find(name);
    if (it == targets.end()) {
      report.unexpected.push_back(key == name ? key : key + " -> " + name);
      continue;
    }
    if (filled.count(name)) {
      throw std::runtime_error(cfg.path + ": init_from map sends both " + filled_from[name] + " and " + key +
                               " to " + name);
    }
    if (it->second.sizes() != tensor.sizes()) {
      std::ostringstream s;
      s << key << (key == name ? "" : " -> " + name) << " (file " << tensor.sizes() << ", model "
        << it->second.sizes() << ")";
      mismatched.push_back(s.str());
      continue;
    }
    filled.insert(name);
    filled_from[name] = key;
    copies.emplace_back(it->second, tensor);
    report.loaded.push_back(name);
  }
  for (const auto& name : target_order) {
    if (filled.count(name)) continue;
    bool allowed = false;
    for (const auto& p : cfg.allow_missing) allowed = allowed || io::starts_with(name, p);
    (allowed ? report.allowed_missing : report.missing).push_back(name);
  }
  if (!mismatched.empty())
    throw std::runtime_error(cfg.path + ": init_from: shape mismatch: " + join_key_list(mismatched));
  if (cfg.strict && (!report.missing.empty() || !report.unexpected.empty())) {
    std::string msg = cfg.path + ": init_from (strict):";
    if (!report.missing.empty())
      msg += " missing keys (not in the file after the map; add a map entry or allow_missing): " +
             join_key_list(report.missing) + ";";
    if (!report.unexpected.empty())
      msg += " unexpected keys (in the file, not in the model; map them to null to drop): " +
             join_key_list(report.unexpected) + ";";
    msg.pop_back();
    throw std::runtime_error(msg);
  }
  if (copies.empty()) throw std::runtime_error(cfg.path + ": init_from loaded nothing (check the map)");
  torch::NoGradGuard no_grad;
  for (auto& [dst, src] : copies) dst.copy_(src);
  return report;
}

}  // namespace limoe::stages

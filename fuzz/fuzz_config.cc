// JSON config files: the strict reader (duplicate keys, number ranges), `_base_` composition and
// the typed getters every stage uses. The input is up to three files joined by NUL bytes:
// config.json, base_a.json, base_b.json in one folder (an empty part: that file is absent), so
// `_base_` lists between them, chains, diamonds and cycles (a -> b -> a, a file its own base) are
// all reachable; the seeds (scripts/fuzz_seeds.py) start with each.
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_support.h"
#include "limoe/config/config.h"

namespace {

const char* const kConfigFiles[] = {"config.json", "base_a.json", "base_b.json"};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fs = std::filesystem;
  const std::vector<std::string> parts = limoe::fuzz::split_at_nul(data, size, std::size(kConfigFiles));
  std::string path;
  for (size_t i = 0; i < std::size(kConfigFiles); ++i) {
    const std::string file = limoe::fuzz::scratch_folder() + "/" + kConfigFiles[i];
    if (i == 0) path = file;
    if (i < parts.size() && (i == 0 || !parts[i].empty()))
      limoe::fuzz::write_scratch_file(kConfigFiles[i], reinterpret_cast<const uint8_t*>(parts[i].data()),
                                      parts[i].size());
    else
      fs::remove(file);
  }
  // Every error names one of the files: the one at fault (a base's syntax error names the base).
  const std::string folder = limoe::fuzz::scratch_folder();
  try {
    limoe::config::Json cfg = limoe::config::resolve_config(path, {});
    if (cfg.is_object()) {
      limoe::config::ConfigObject c(cfg, "", path);
      for (const auto& [key, value] : cfg.items()) {
        try {
          c.get<int64_t>(key, 0);
        } catch (const std::runtime_error& e) {
          limoe::fuzz::require_names_source(e, path);
        }
        try {
          c.get<std::vector<double>>(key, {});
        } catch (const std::runtime_error& e) {
          limoe::fuzz::require_names_source(e, path);
        }
      }
    }
  } catch (const std::runtime_error& e) {
    limoe::fuzz::require_names_source(e, folder);
  }
  return 0;
}

// JSON config files: the strict reader (duplicate keys, number ranges, `_base_` lists) and the
// typed getters every stage uses.
#include <stdexcept>
#include <string>

#include "fuzz_support.h"
#include "limoe/config/config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = limoe::fuzz::write_scratch_file("config.json", data, size);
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
    limoe::fuzz::require_names_source(e, path);
  }
  return 0;
}

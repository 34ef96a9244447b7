// The output checks of limoe_train's subcommands (docs/reliability.md section 1): the general
// rules live in limoe/io/output_guard.h; this adds what only the tools know (a checkpoint given as
// a work folder, and that no output ever replaces a training checkpoint, --force or not).
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "limoe/io/output_guard.h"
#include "stages/engine/checkpoint.h"

namespace limoe::tools {

// The checkpoint file a --checkpoint argument names (a work folder: its checkpoints/last.ckpt).
inline std::string checkpoint_file_of(const std::string& arg) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(arg, ec)) return (fs::path(arg) / "checkpoints" / "last.ckpt").string();
  return arg;
}

// An output file of a command: not an input, not a folder, not a training checkpoint, and an
// existing file only with --force.
inline void check_output_file(const std::string& option, const std::string& out, const std::vector<io::InputPath>& inputs,
                              bool force) {
  io::refuse_output_over_inputs(option, out, inputs, false);
  std::error_code ec;
  if (std::filesystem::is_regular_file(out, ec) && stages::is_checkpoint_file(out))
    throw std::invalid_argument(option + " " + out + ": is a training checkpoint; outputs never replace checkpoints "
                                "(--force or not): choose another " + option);
  io::refuse_existing_output_file(option, out, force);
}

// Every data folder a resolved config reads: each string "root" under "data" (data.train.root,
// data.val.root, ...), as inputs named by their JSON path.
inline void collect_data_roots(const nlohmann::json& j, const std::string& path, std::vector<io::InputPath>& out) {
  if (!j.is_object()) return;
  for (const auto& [key, value] : j.items()) {
    const std::string here = path + "." + key;
    if (key == "root" && value.is_string() && !value.get<std::string>().empty())
      out.push_back({here, value.get<std::string>()});
    else
      collect_data_roots(value, here, out);
  }
}

inline std::vector<io::InputPath> config_data_roots(const nlohmann::json& config) {
  std::vector<io::InputPath> roots;
  if (config.is_object() && config.contains("data")) collect_data_roots(config["data"], "data", roots);
  return roots;
}

// A training run's --work-dir: never a data root nor inside one (checkpoints, metrics.jsonl and
// loadings/ would land among the scans, and an infer/generate over the data could remove them).
inline void check_work_dir(const std::string& work_dir, const nlohmann::json& config) {
  io::refuse_output_over_inputs("--work-dir", work_dir, config_data_roots(config), false);
}

}  // namespace limoe::tools

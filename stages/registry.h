// The training stages by name (like backbones/registry.h for nets): what `limoe_train <stage>`
// and `limoe_train demo` run, each reading its config strictly, building its task, trainer and
// hooks, and recording its name in every checkpoint (extra.stage). Not for: argument parsing
// (tools/) or the stages' own work (their folders).
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "stages/engine/trainer.h"

namespace limoe::stages {

struct StageDefinition {
  std::string name;     // the subcommand: "pretrain", "pretrain-2d", "probe", "finetune", "cml", "sms"
  std::string summary;  // one line for --help
  // Trains one run of the stage on `config` (resolved; `source` names it in errors) and returns
  // its last validation record (null when the stage or the config has no validation).
  nlohmann::json (*run)(const nlohmann::json& config, const std::string& source, const RunOptions& options);
};

// In pipeline order.
const std::vector<StageDefinition>& registered_stages();
// Throws std::invalid_argument listing the names when `name` is not registered.
const StageDefinition& find_stage(const std::string& name);
// find_stage(name).run with options.stage = name.
nlohmann::json run_stage(const std::string& name, const nlohmann::json& config, const std::string& source,
                         RunOptions options);

}  // namespace limoe::stages

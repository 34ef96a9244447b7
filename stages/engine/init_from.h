// Weight transfer between stages: load a model state from another stage's checkpoint (or a plain
// torch archive) with key-prefix remapping and strict reporting of missing and unexpected keys.
// Not for: resuming a run (checkpoint.h restores the exact same model, optimizer and RNGs).
#pragma once

#include <torch/torch.h>

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "limoe/config/config.h"
#include "stages/engine/checkpoint.h"

namespace limoe::stages {

// "init_from": {"path": "...", "map": {"old.prefix.": "new.prefix.", "dropped.": null},
//               "allow_missing": ["head."], "strict": true}
// map: each source key is renamed by the longest matching prefix; a null target drops the keys
// on purpose. When the map is non-empty, source keys that no entry matches count as unexpected
// (nothing moves between stages by accident). An empty map keeps every name as it is.
// allow_missing: prefixes of model keys that may stay at their initial values.
struct InitFromConfig {
  std::string path;
  std::vector<std::pair<std::string, std::optional<std::string>>> map;
  std::vector<std::string> allow_missing;
  bool strict = true;

  static InitFromConfig read(config::ConfigObject obj);
};

struct InitFromReport {
  std::vector<std::string> loaded;      // model keys filled from the file
  std::vector<std::string> missing;     // model keys not filled and not allowed to be missing
  std::vector<std::string> allowed_missing;  // model keys not filled, covered by allow_missing
  std::vector<std::string> unexpected;  // source keys (original names) with nowhere to go
  std::vector<std::string> dropped;     // source keys a null map entry dropped
  std::string summary() const;
};

// Reads the model tensors of a checkpoint (save_checkpoint) or of a torch archive written by
// torch::save(module) (nested archives flattened to dotted names). Throws naming the file.
StateDict read_model_weights(const std::string& path);

// Applies the map to `source` and copies the result into `model`. A shape mismatch is always an
// error; with strict, so are missing and unexpected keys (the message names the file and keys).
// Nothing is copied when it throws.
InitFromReport init_from(torch::nn::Module& model, const InitFromConfig& cfg);
InitFromReport init_from(torch::nn::Module& model, const StateDict& source, const InitFromConfig& cfg);

}  // namespace limoe::stages

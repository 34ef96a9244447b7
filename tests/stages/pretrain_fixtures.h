// Shared helpers of the stage-1 and probe tests: a small synthetic dataset on disk (generated
// once per process), tiny model configs and quiet trainer options.
// Not for: the engine's own fixtures (engine_fixtures.h).
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <map>
#include <string>

#include "stages/engine/trainer.h"

namespace limoe::test {

// A nuscenes-like synthetic dataset in the SemanticKITTI layout (1 camera, images + masks),
// `scans` scans from seed `seed`, generated once per (scans, seed) into the build tree.
std::filesystem::path synthetic_dataset(int scans, uint64_t seed);

// configs/_base_/models/<name>.json's model.backbone, with `overrides` merged on top.
nlohmann::json tiny_backbone(const std::string& name, const nlohmann::json& overrides = nlohmann::json::object());

// A small_cnn image encoder at a quarter width.
nlohmann::json tiny_image_encoder();

// Run options writing into `dir`, with progress and log lines swallowed.
stages::RunOptions quiet_run(const std::filesystem::path& dir, const nlohmann::json& config);

// Records the losses of every step.
struct LossRecorder : stages::Hook {
  std::map<int64_t, double> loss;
  void after_step(stages::Trainer&, const stages::StepResult& r) override { loss[r.step] = r.losses.at("loss"); }
};

}  // namespace limoe::test

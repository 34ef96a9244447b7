// Shared helpers of the CML, SMS and analysis tests: a small, sparse synthetic dataset on disk
// (few azimuth steps and a small camera, so a step of three tiny nets takes a fraction of a
// second) and tiny CML / SMS configs. Not for: the stage-1 fixtures (pretrain_fixtures.h).
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "limoe/config/config.h"
#include "stages/engine/trainer.h"

namespace limoe::test {

// `scans` nuscenes-like scans (32 beams, +10/-30 deg, 120 azimuth steps, one 224x112 camera) in the
// SemanticKITTI layout, generated once per process.
std::filesystem::path mixture_dataset(int scans = 4);

// Augmentation that changes nothing (for runs that must see the same batch every step).
nlohmann::json no_augment();

// A CML config over mixture_dataset: experts picked from range (FRNet, 32x120 range image), voxel (MinkUNet), point
// (SPVCNN), all tiny and random, a tiny MinkUNet student, 16-D embeddings, 40 SLIC segments.
nlohmann::json tiny_cml_config(const std::vector<std::string>& experts, const std::string& strategy = "moe",
                               int max_scans = 2);

// An SMS config over mixture_dataset with the given nets (range, voxel, point), val = the same scans.
nlohmann::json tiny_sms_config(const std::vector<std::string>& nets, const std::string& strategy = "moe",
                               int max_scans = 2);

// Trainer keys: max_steps, batch 2, no workers, constant lr.
nlohmann::json tiny_engine_json(int64_t max_steps, double lr);

// {engine keys} merged into a stage config.
nlohmann::json with_engine(nlohmann::json stage, int64_t max_steps, double lr);

// Config::read (CmlConfig, SmsConfig) of `j` after the engine's keys; any other key is an error.
template <typename Config>
Config read_stage_config(const nlohmann::json& j) {
  config::ConfigObject root(j, "", "test");
  stages::EngineConfig::read(root);
  Config c = Config::read(root);
  root.finish();
  return c;
}

// The engine's keys of `j` (the stage's own keys are left unread).
stages::EngineConfig engine_of(const nlohmann::json& j);

// A batch plan of `indices`; item `i` has the seed `seed_base + i`.
stages::BatchPlan plan_of(const std::vector<int64_t>& indices, uint64_t seed_base);

}  // namespace limoe::test

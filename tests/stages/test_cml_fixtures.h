// Shared helpers of the CML, SMS and analysis tests: a small, sparse synthetic dataset on disk
// (few azimuth steps and a small camera, so a step of three tiny nets takes a fraction of a
// second) and tiny CML / SMS configs. Not for: the stage-1 fixtures (pretrain_fixtures.h).
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "stages/trainer.h"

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

}  // namespace limoe::test

// Benchmark submission layouts of `infer --submission`: nuScenes-lidarseg (uint8 class ids 1..16
// per keyframe point in lidarseg/<split>/<lidar sample_data token>_lidarseg.bin, plus
// <split>/submission.json with the "meta" flags) and SemanticKITTI (sequences/SS/predictions/
// NNNNNN.label, predict.h). Not for: running the model (predict.h) or reading datasets.
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace limoe::stages {

struct SubmissionOptions {
  std::string format;          // "" (infer's usual files) | "semantickitti" | "nuscenes"
  std::string split = "test";  // nuScenes: the eval set folder name (train | val | test | ...)
  // nuScenes: JSON {"<model class>": "<nuScenes class>", ...} for models whose classes are not the
  // 16 nuScenes ones (e.g. configs/submission/synthetic_to_nuscenes.json); "" = by class name.
  std::string class_map;
  // submission.json "meta" (nuScenes-lidarseg challenge rules; docs/evaluation.md).
  bool use_camera = false, use_lidar = true, use_radar = false, use_map = false, use_external = false;
};

// The 16 nuScenes-lidarseg challenge classes; class id = index + 1 (0 = ignore, never predicted).
inline constexpr std::array<const char*, 16> kNuScenesLidarsegClasses = {
    "barrier",    "bicycle",   "bus",     "car",     "construction_vehicle", "motorcycle",
    "pedestrian", "traffic_cone", "trailer", "truck", "driveable_surface",    "other_flat",
    "sidewalk",   "terrain",   "manmade", "vegetation"};

// Throws std::invalid_argument naming `option` for a format other than "", semantickitti, nuscenes.
void check_submission_format(const std::string& format, const std::string& option = "--submission");

// Challenge class id (1..16) of each model class 0..C-1. Without `class_map` the model must predict
// exactly the 16 nuScenes classes (any order, by name); with it every model class must be a key
// naming a nuScenes class. Throws naming `checkpoint` (and the map file) otherwise.
std::vector<int64_t> nuscenes_submission_ids(const std::vector<std::string>& model_classes, const std::string& class_map,
                                             const std::string& checkpoint);

// {"meta": {"use_camera", "use_lidar", "use_radar", "use_map", "use_external"}} (all booleans).
nlohmann::json nuscenes_submission_meta(const SubmissionOptions& options);

}  // namespace limoe::stages

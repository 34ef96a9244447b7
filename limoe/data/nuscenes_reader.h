// nuScenes-layout datasets (v1.0 tables, LIDAR_TOP .pcd.bin, lidarseg, six cameras) into Scans.
// Not for: table parsing details (nuscenes_tables.h), the merging maths of sweeps (sweeps.h) or boxes.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "limoe/data/label_map.h"
#include "limoe/data/nuscenes_tables.h"
#include "limoe/data/scan.h"
#include "limoe/data/sweeps.h"

namespace limoe::data {

struct NuScenesOptions {
  std::string root;                     // folder holding v1.0-<x>/, samples/, lidarseg/
  std::string version = "v1.0-mini";    // table folder name (Lyft: "v1.01-train")
  std::string label_map = "nuscenes";   // name or JSON path; lidarseg ids are category indices
  std::vector<std::string> cameras = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT",
                                      "CAM_BACK",  "CAM_BACK_LEFT",   "CAM_FRONT_LEFT"};
  bool load_images = true;              // else cameras carry calibration and size only
  bool load_labels = true;              // lidarseg labels when the lidarseg table is present
  std::string lidar_channel = "LIDAR_TOP";
};

// Everything about one key frame that the tables know, before any point or pixel is read.
struct NuScenesFrame {
  std::string sample_token;
  std::string lidar_token;        // LiDAR sample_data token (names the lidarseg file)
  std::string lidar_path;         // absolute path of the .pcd.bin
  std::string lidarseg_path;      // "" when there is no lidarseg record (or labels are off)
  double timestamp = 0;           // LiDAR time, µs
  Mat4 lidar_to_ego{};
  Mat4 ego_to_global{};           // at LiDAR time
  std::vector<Camera> cameras;    // name, image_path, size, K, full-chain lidar_to_cam; no pixels
};

class NuScenesDataset {
 public:
  // Loads and joins the tables; every sample must have a key-frame record for the LiDAR channel
  // and for each requested camera (else an error naming the sample and channel).
  explicit NuScenesDataset(NuScenesOptions options);

  size_t size() const { return sample_tokens_.size(); }  // key-frame samples, in sample.json order
  std::string id(size_t i) const;                        // sample token
  NuScenesFrame frame(size_t i) const;
  // Points [N, 4] (x, y, z, intensity), ring from column 5, labels (lidarseg), cameras, ego pose.
  Scan get(size_t i) const;
  const LabelMap& label_map() const { return label_map_; }

  // The key frame `step` samples after sample i in the same scene (scene_token; ordered by
  // timestamp), or nullopt past the scene's ends.
  std::optional<size_t> neighbour(size_t i, int64_t step) const;
  // Sample i's LiDAR points and up to `count` earlier LiDAR records of its chain (sample_data
  // "prev" links: the non-key-frame sweeps, then earlier key frames), each ego-motion compensated
  // into the key frame's LiDAR frame through calibrated_sensor and ego_pose (docs/formats.md 2.6),
  // with the time lag in seconds. The chain ends at the scene's start: then fewer are merged.
  // A sweep file that is missing or broken throws naming the file.
  MultiSweep sweeps(size_t i, int64_t count) const;

  const NuScenesTables& tables() const { return tables_; }
  const NuScenesOptions& options() const { return options_; }

 private:
  NuScenesOptions options_;
  LabelMap label_map_;
  NuScenesTables tables_;
  std::vector<std::string> sample_tokens_;
  std::vector<size_t> scene_order_;       // sample index -> position in its scene
  std::vector<std::vector<size_t>> scene_samples_;  // per scene: sample indices by timestamp
  std::vector<size_t> scene_of_;          // sample index -> scene_samples_ row
  bool lidarseg_expected_ = false;  // some key frame has lidarseg, so every one must
};

// A nuScenes LiDAR file: 5 float32 per point (x, y, z, intensity, ring). Returns points [N, 4]
// and ring [N] int64; throws when the size is not a multiple of 20 bytes, a value is NaN/Inf or a
// ring value is not a non-negative integer.
Scan read_nuscenes_pcd_bin(const std::string& path);

}  // namespace limoe::data

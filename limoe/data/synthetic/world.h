// The synthetic world's public API: options and presets, generating one scan (in memory, as a Scan
// or with the raw ids and timing a writer needs), and writing whole datasets in the SemanticKITTI
// or nuScenes layout so that the real readers load them.
// Not for: reading datasets (kitti_reader.h, nuscenes_reader.h); the scene/sensor internals live
// in scene.h, lidar.h and camera.h.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "limoe/data/label_map.h"
#include "limoe/data/scan.h"

namespace limoe::data {

struct SyntheticOptions {
  std::string preset = "nuscenes-like";
  // Sensor (defaults = nuscenes-like: HDL-32E-like).
  int beams = 32;
  double fov_up_deg = 10.0, fov_down_deg = -30.0;
  int azimuth_steps = 1084;
  double max_range = 70;      // m; returns beyond are dropped
  double range_noise = 0.02;  // m, sigma of the Gaussian range error
  double dropout = 0.05;      // probability of losing a return
  // Cameras: CAM_FRONT, CAM_FRONT_RIGHT, CAM_BACK_RIGHT, CAM_BACK, CAM_BACK_LEFT, CAM_FRONT_LEFT
  // (the first num_cameras of these, 0..6).
  int num_cameras = 1;
  int image_width = 448, image_height = 224;
  uint64_t seed = 0;
  int scans_per_scene = 10;   // consecutive scans share one street while the ego drives on
  // Conventions of the generated points (the writers set this themselves):
  //   "kitti":    x forward, y left, z up; intensity in [0, 1]; cameras fire with the LiDAR.
  //   "nuscenes": x right, y forward, z up; intensity 0..255; each camera fires a few tens of ms
  //               before/after the LiDAR and is rendered from the ego pose at its own time.
  std::string convention = "nuscenes";
  // Storage order of the returns, as the real sensor writes them:
  //   "ring-major":   ring by ring, top beam first, ring 0 = top (HDL-64E, SemanticKITTI);
  //   "column-major": firing column by column, ring 0 = bottom (HDL-32E, nuScenes).
  std::string point_order = "column-major";
  double scan_period = 0.5;   // s between consecutive scans (nuScenes key frames 2 Hz, KITTI 10 Hz)
  // LiDAR-only sweeps before each key frame (nuScenes layout: non-key-frame LIDAR_TOP records in
  // sweeps/, as the real 20 Hz sensor between its 2 Hz key frames). Sweep k lies k * sweep_period
  // before its key frame; the first key frame of a scene has none (as a scene's start on disk).
  int sweeps_per_scan = 0;
  double sweep_period = 0.05;
  double lidar_height = 1.84; // m above the ground

  // "nuscenes-like" (32 beams, +10/-30 deg, 1084 steps) or "kitti-like" (64 beams, +3/-25 deg,
  // 2048 steps). Throws std::invalid_argument naming the preset otherwise.
  static SyntheticOptions from_preset(const std::string& name);
  // Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

// Everything one generated scan has, with raw ids (what the writers put on disk).
struct SyntheticCameraFrame {
  std::string channel;                 // CAM_FRONT ... (KITTI layout: image_2)
  int width = 0, height = 0;
  std::array<double, 9> intrinsics{};  // 3x3 row-major K
  std::array<double, 16> cam_to_ego{}; // 4x4 row-major sensor pose in the ego frame
  std::array<double, 16> ego_to_global{};  // ego pose at this camera's timestamp
  std::array<double, 16> lidar_to_cam{};   // full chain incl. the ego motion between the two times
  int64_t timestamp_us = 0;
  std::vector<uint8_t> rgb;            // H * W * 3
  std::vector<uint8_t> mask;           // H * W raw class ids, 0 = no object (sky)
};

struct SyntheticFrame {
  int64_t index = 0, scene = 0, frame_in_scene = 0;
  int64_t timestamp_us = 0;            // LiDAR time
  std::vector<float> points;           // N * 4 in the options' convention (frame, intensity scale)
  std::vector<int32_t> ring;           // N
  std::vector<uint8_t> raw_labels;     // N raw class ids (configs/label_maps/synthetic.json)
  std::vector<uint16_t> instances;     // N, 0 for stuff
  std::array<double, 16> lidar_to_ego{};
  std::array<double, 16> ego_to_global{};  // at LiDAR time
  std::vector<SyntheticCameraFrame> cameras;
  int64_t num_points() const { return static_cast<int64_t>(ring.size()); }
};

class SyntheticWorld {
 public:
  explicit SyntheticWorld(SyntheticOptions options);

  // Scan `index` (>= 0): scene index / scans_per_scene, frame index % scans_per_scene. Points,
  // ring, labels (train ids of the "synthetic" label map), cameras with image, class_mask (train
  // ids), intrinsics and lidar_to_cam, ego pose. Depends only on (options, index).
  Scan generate(int64_t index) const;
  SyntheticFrame generate_frame(int64_t index) const;
  // LiDAR sweep k (1..sweeps_per_scan) before key frame `index`: points, ring, labels and poses
  // at its own time, no cameras; timestamp_us is the sweep's. Throws for frame_in_scene 0 or k
  // out of range.
  SyntheticFrame generate_sweep(int64_t index, int k) const;

  // Calibration that does not change between scans (for calib.txt / calibrated_sensor).
  std::array<double, 9> camera_intrinsics(int camera) const;
  std::array<double, 16> camera_to_ego(int camera) const;
  std::array<double, 16> lidar_to_ego() const;
  static std::string camera_channel(int camera);  // CAM_FRONT, CAM_FRONT_RIGHT, ...

  const LabelMap& label_map() const { return label_map_; }
  const SyntheticOptions& options() const { return options_; }

 private:
  // Key frame `index` (sweep 0) or its sweep k, k * sweep_period earlier without cameras.
  SyntheticFrame frame_at(int64_t index, int sweep) const;

  SyntheticOptions options_;
  LabelMap label_map_;
  std::vector<int64_t> raw_to_train_;  // indexed by raw id
};

// Writes <root>/sequences/<sequence>/{velodyne/NNNNNN.bin, labels/NNNNNN.label,
// image_2/NNNNNN.png + NNNNNN.mask.png, calib.txt, poses.txt, times.txt} for scans 0..num_scans-1 (convention forced to
// "kitti"; at most one camera, written as image_2). Every file is written atomically.
void write_kitti_layout(const SyntheticOptions& options, const std::string& root, int64_t num_scans,
                        const std::string& sequence = "00",
                        std::function<void(int64_t done, int64_t total)> progress = {});

// Writes <root>/v1.0-mini/*.json, samples/LIDAR_TOP/*.pcd.bin, samples/CAM_*/*.png (+ .mask.png)
// and lidarseg/v1.0-mini/<token>_lidarseg.bin (convention forced to "nuscenes"): one scene per
// scans_per_scene scans, a moving ego, cameras at their own timestamps; with sweeps_per_scan > 0
// also sweeps/LIDAR_TOP/*.pcd.bin as non-key-frame records chained by prev/next.
void write_nuscenes_layout(const SyntheticOptions& options, const std::string& root, int64_t num_scans,
                           std::function<void(int64_t done, int64_t total)> progress = {});

}  // namespace limoe::data

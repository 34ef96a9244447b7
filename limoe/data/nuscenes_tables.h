// nuScenes v1.0 relational JSON tables (also Lyft Level 5, same schema): load, index, join.
// Not for: reading point clouds or images (nuscenes_reader.h) or annotations/boxes.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "limoe/data/rigid_transform.h"

namespace limoe::data {

struct NuSample {
  std::string token, scene_token;
  double timestamp = 0;  // µs
};

struct NuSampleData {
  std::string token, sample_token, ego_pose_token, calibrated_sensor_token;
  std::string filename;    // relative to the dataset root
  std::string fileformat;  // "pcd", "jpg", Lyft: "bin", "jpeg"
  int64_t width = 0, height = 0;  // 0 for non-cameras
  double timestamp = 0;    // µs
  bool is_key_frame = false;
  std::string prev, next;  // same sensor's previous / next record ("" at a scene's ends or when absent)
};

struct NuCalibratedSensor {
  std::string token, sensor_token;
  Vec3 translation{};  // sensor -> ego: p_ego = R(q) p_sensor + t
  Quat rotation{};     // [w, x, y, z]
  std::optional<Mat3> camera_intrinsic;  // only for cameras
};

struct NuEgoPose {
  std::string token;
  Vec3 translation{};  // ego -> global
  Quat rotation{};
  double timestamp = 0;
};

struct NuSensor {
  std::string token, channel, modality;
};

struct NuLidarseg {
  std::string token, sample_data_token, filename;
};

// All tables of one version folder (e.g. <root>/v1.0-mini). Every foreign key is resolved at load,
// so lookups after load() cannot dangle; any error names the table file, record and field.
class NuScenesTables {
 public:
  // Required: sample, sample_data, calibrated_sensor, ego_pose, sensor (sample_data's "prev" and
  // "next" are optional and not resolved here: subsets of the tables, such as the Lyft fixture,
  // keep links into records they left out). Optional: scene (checks
  // sample.scene_token), lidarseg (labels), category (its `index` values must be unique).
  static NuScenesTables load(const std::string& table_dir);

  const std::string& dir() const { return dir_; }
  const std::vector<NuSample>& samples() const { return samples_; }
  size_t num_sample_data() const { return sample_data_.size(); }
  bool has_lidarseg_table() const { return has_lidarseg_; }

  const NuSample& sample(const std::string& token) const;
  const NuSampleData& sample_data(const std::string& token) const;
  const NuSampleData* find_sample_data(const std::string& token) const;  // nullptr when absent
  const NuCalibratedSensor& calibrated_sensor(const std::string& token) const;
  const NuEgoPose& ego_pose(const std::string& token) const;
  const NuSensor& sensor(const std::string& token) const;
  const NuSensor& sensor_of(const NuSampleData& sd) const;

  // channel -> key-frame sample_data token of a sample (the devkit's sample['data']).
  const std::map<std::string, std::string>& keyframes(const std::string& sample_token) const;
  // The lidarseg record of a LiDAR sample_data, or nullptr.
  const NuLidarseg* lidarseg_for(const std::string& sample_data_token) const;

  Mat4 sensor_to_ego(const NuSampleData& sd) const;  // calibrated_sensor as 4x4
  Mat4 ego_to_global(const NuSampleData& sd) const;  // ego_pose at sd's time as 4x4
  // Full chain inv(cam2ego) · inv(ego2global(t_cam)) · ego2global(t_lidar) · lidar2ego (docs/formats.md 2.5).
  Mat4 lidar_to_camera(const NuSampleData& lidar, const NuSampleData& camera) const;

 private:
  std::string dir_;
  std::vector<NuSample> samples_;
  std::vector<NuSampleData> sample_data_;
  std::vector<NuCalibratedSensor> calibrated_sensors_;
  std::vector<NuEgoPose> ego_poses_;
  std::vector<NuSensor> sensors_;
  std::vector<NuLidarseg> lidarseg_;
  bool has_lidarseg_ = false;
  std::unordered_map<std::string, size_t> sample_index_, sample_data_index_, calibrated_sensor_index_,
      ego_pose_index_, sensor_index_, lidarseg_by_sample_data_;
  std::unordered_map<std::string, std::map<std::string, std::string>> keyframes_;
};

}  // namespace limoe::data

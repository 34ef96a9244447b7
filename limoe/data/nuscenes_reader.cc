// nuScenes layout reader: table join -> frame -> files.
#include "limoe/data/nuscenes_reader.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <stdexcept>

#include "limoe/data/camera_files.h"
#include "limoe/data/file_bytes.h"
#include "limoe/data/point_file.h"

namespace limoe::data {
namespace {

namespace fs = std::filesystem;

const std::string& keyframe_token(const NuScenesTables& t, const std::string& sample, const std::string& channel) {
  const auto& kf = t.keyframes(sample);
  auto it = kf.find(channel);
  if (it == kf.end()) {
    std::string have;
    for (const auto& [ch, tok] : kf) have += (have.empty() ? "" : ", ") + ch;
    throw std::runtime_error(t.dir() + ": sample " + sample + " has no key-frame sample_data for channel " +
                             channel + " (it has: " + (have.empty() ? "none" : have) + ")");
  }
  return it->second;
}

}  // namespace

Scan read_nuscenes_pcd_bin(const std::string& path) {
  const at::Tensor raw = read_float_records(path, 5, "nuScenes LiDAR file");
  const float* v = raw.data_ptr<float>();
  for (int64_t i = 0; i < raw.size(0); ++i) {
    const float r = v[i * 5 + 4];
    if (r < 0 || r != std::floor(r))
      throw std::runtime_error(path + ": point " + std::to_string(i) + " has ring " + std::to_string(r) +
                               ", expected a non-negative integer in column 5");
  }
  Scan s;
  s.points = raw.narrow(1, 0, 4).contiguous();
  s.ring = raw.select(1, 4).to(at::kLong);
  s.source = path;
  s.id = fs::path(path).filename().string();
  return s;
}

NuScenesDataset::NuScenesDataset(NuScenesOptions options) : options_(std::move(options)) {
  label_map_ = LabelMap::load(options_.label_map);
  if (options_.root.empty()) throw std::runtime_error("nuScenes dataset: root folder is empty");
  require_directory(options_.root, "nuScenes dataset root");
  tables_ = NuScenesTables::load((fs::path(options_.root) / options_.version).string());
  for (const NuSample& s : tables_.samples()) {
    const NuSampleData& lidar = tables_.sample_data(keyframe_token(tables_, s.token, options_.lidar_channel));
    if (tables_.sensor_of(lidar).modality != "lidar")
      throw std::runtime_error(tables_.dir() + ": channel " + options_.lidar_channel + " of sample " + s.token +
                               " is not a lidar");
    for (const auto& cam : options_.cameras) {
      const NuSampleData& sd = tables_.sample_data(keyframe_token(tables_, s.token, cam));
      if (!tables_.calibrated_sensor(sd.calibrated_sensor_token).camera_intrinsic)
        throw std::runtime_error(tables_.dir() + "/calibrated_sensor.json: record " + sd.calibrated_sensor_token +
                                 " of camera " + cam + " has no camera_intrinsic");
    }
    sample_tokens_.push_back(s.token);
    lidarseg_expected_ = lidarseg_expected_ || tables_.lidarseg_for(lidar.token) != nullptr;
  }
  if (sample_tokens_.empty()) throw std::runtime_error(tables_.dir() + "/sample.json: no samples");
  // Consecutive key frames: the samples of one scene by timestamp (what sample.prev/next link).
  std::map<std::string, size_t> scene_row;
  scene_of_.resize(sample_tokens_.size());
  for (size_t i = 0; i < sample_tokens_.size(); ++i) {
    const auto [it, added] = scene_row.emplace(tables_.sample(sample_tokens_[i]).scene_token, scene_samples_.size());
    if (added) scene_samples_.emplace_back();
    scene_of_[i] = it->second;
    scene_samples_[it->second].push_back(i);
  }
  scene_order_.resize(sample_tokens_.size());
  for (auto& members : scene_samples_) {
    std::stable_sort(members.begin(), members.end(), [&](size_t a, size_t b) {
      return tables_.sample(sample_tokens_[a]).timestamp < tables_.sample(sample_tokens_[b]).timestamp;
    });
    for (size_t k = 0; k < members.size(); ++k) scene_order_[members[k]] = k;
  }
}

std::optional<size_t> NuScenesDataset::neighbour(size_t i, int64_t step) const {
  id(i);  // range check with the dataset's message
  const auto& members = scene_samples_[scene_of_[i]];
  const int64_t at = static_cast<int64_t>(scene_order_[i]) + step;
  if (at < 0 || at >= static_cast<int64_t>(members.size())) return std::nullopt;
  return members[static_cast<size_t>(at)];
}

MultiSweep NuScenesDataset::sweeps(size_t i, int64_t count) const {
  if (count < 0) throw std::invalid_argument("nuScenes sweeps: count must be >= 0, got " + std::to_string(count));
  const NuScenesFrame f = frame(i);
  const Scan key = read_nuscenes_pcd_bin(f.lidar_path);
  const NuSampleData* sd = &tables_.sample_data(f.lidar_token);
  std::vector<SweepPart> parts;
  const fs::path root(options_.root);
  while (static_cast<int64_t>(parts.size()) < count && !sd->prev.empty()) {
    const NuSampleData* earlier = tables_.find_sample_data(sd->prev);
    if (!earlier)
      throw std::runtime_error(tables_.dir() + "/sample_data.json: record " + sd->token + ": prev '" + sd->prev +
                               "' not found, so the sweeps of sample " + f.sample_token + " cannot be read");
    sd = earlier;
    SweepPart part;
    part.source = (root / sd->filename).string();
    require_file(part.source, "nuScenes LiDAR sweep (sample_data " + sd->token + ")");
    part.points = read_nuscenes_pcd_bin(part.source).points;
    part.sweep_to_key = sweep_to_key_transform(f.lidar_to_ego, f.ego_to_global, tables_.sensor_to_ego(*sd),
                                               tables_.ego_to_global(*sd));
    part.time_lag = (f.timestamp - sd->timestamp) * 1e-6;
    parts.push_back(std::move(part));
  }
  return merge_sweeps(key.points, f.lidar_path, parts);
}

std::string NuScenesDataset::id(size_t i) const {
  if (i >= sample_tokens_.size())
    throw std::out_of_range("nuScenes dataset " + options_.root + ": index " + std::to_string(i) +
                            " out of range (size " + std::to_string(sample_tokens_.size()) + ")");
  return sample_tokens_[i];
}

NuScenesFrame NuScenesDataset::frame(size_t i) const {
  NuScenesFrame f;
  f.sample_token = id(i);
  const fs::path root(options_.root);
  const NuSampleData& lidar = tables_.sample_data(keyframe_token(tables_, f.sample_token, options_.lidar_channel));
  f.lidar_token = lidar.token;
  f.lidar_path = (root / lidar.filename).string();
  f.timestamp = lidar.timestamp;
  f.lidar_to_ego = tables_.sensor_to_ego(lidar);
  f.ego_to_global = tables_.ego_to_global(lidar);
  if (options_.load_labels) {
    if (const NuLidarseg* seg = tables_.lidarseg_for(lidar.token)) {
      f.lidarseg_path = (root / seg->filename).string();
    } else if (lidarseg_expected_) {
      // A lidarseg table that covers some key frames but not this one is a broken export.
      throw std::runtime_error(tables_.dir() + "/lidarseg.json: no record for LiDAR sample_data " + lidar.token +
                               " of sample " + f.sample_token);
    }
  }
  for (const auto& cam : options_.cameras) {
    const NuSampleData& sd = tables_.sample_data(keyframe_token(tables_, f.sample_token, cam));
    Camera c;
    c.name = cam;
    c.image_path = (root / sd.filename).string();
    c.token = sd.token;
    c.width = sd.width;
    c.height = sd.height;
    c.intrinsics = *tables_.calibrated_sensor(sd.calibrated_sensor_token).camera_intrinsic;
    c.lidar_to_cam = tables_.lidar_to_camera(lidar, sd);
    f.cameras.push_back(std::move(c));
  }
  return f;
}

Scan NuScenesDataset::get(size_t i) const {
  NuScenesFrame f = frame(i);
  Scan s = read_nuscenes_pcd_bin(f.lidar_path);
  s.id = f.sample_token;
  s.ego_pose = f.ego_to_global;
  if (!f.lidarseg_path.empty())
    s.labels = label_map_.map(read_uint8_labels(f.lidarseg_path, s.num_points()), f.lidarseg_path);
  for (Camera& c : f.cameras) {
    if (options_.load_images) load_camera_pixels(c, label_map_);
    else load_camera_size(c);
    s.cameras.push_back(std::move(c));
  }
  validate_scan(s, label_map_.num_classes());
  return s;
}

}  // namespace limoe::data

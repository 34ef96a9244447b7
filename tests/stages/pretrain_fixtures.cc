// Synthetic data and tiny configs for the stage-1 and probe tests.
#include "tests/stages/pretrain_fixtures.h"

#include <mutex>
#include <sstream>

#include "limoe/config/config.h"
#include "limoe/data/synthetic/world.h"
#include "tests/support/fixtures.h"

namespace limoe::test {
namespace fs = std::filesystem;

fs::path synthetic_dataset(int scans, uint64_t seed) {
  static std::mutex mutex;
  static std::map<std::pair<int, uint64_t>, fs::path> made;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = made.find({scans, seed});
  if (it != made.end()) return it->second;
  const fs::path dir = scratch_dir("s1_synthetic_" + std::to_string(scans) + "_" + std::to_string(seed));
  data::SyntheticOptions o = data::SyntheticOptions::from_preset("nuscenes-like");
  o.seed = seed;
  o.num_cameras = 1;
  data::write_kitti_layout(o, dir.string(), scans);
  made[{scans, seed}] = dir;
  return dir;
}

nlohmann::json tiny_backbone(const std::string& name, const nlohmann::json& overrides) {
  nlohmann::json cfg = config::load_config(source_path("configs/_base_/models/" + name + ".json").string());
  nlohmann::json b = cfg.at("model").at("backbone");
  config::merge_into(b, overrides);
  return b;
}

nlohmann::json tiny_image_encoder() { return {{"type", "small_cnn"}, {"width", 0.25}, {"blocks", 1}, {"feature_dim", 32}}; }

stages::RunOptions quiet_run(const fs::path& dir, const nlohmann::json& config) {
  stages::RunOptions o;
  o.work_dir = dir.string();
  o.progress = false;
  o.resolved_config = config;
  static std::ostringstream sink;
  o.log_stream = &sink;
  return o;
}

}  // namespace limoe::test

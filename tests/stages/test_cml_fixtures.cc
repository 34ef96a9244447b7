// A sparse synthetic dataset and tiny configs for the CML, SMS and analysis tests.
#include "tests/stages/test_cml_fixtures.h"

#include <mutex>

#include "limoe/config/config.h"
#include "limoe/data/synthetic/world.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/support/fixtures.h"

namespace limoe::test {
namespace fs = std::filesystem;

fs::path mixture_dataset(int scans) {
  static std::mutex mutex;
  static std::map<int, fs::path> made;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = made.find(scans);
  if (it != made.end()) return it->second;
  const fs::path dir = scratch_dir("mixture_synthetic_" + std::to_string(scans));
  data::SyntheticOptions o = data::SyntheticOptions::from_preset("nuscenes-like");
  o.seed = 11;
  o.num_cameras = 1;
  o.azimuth_steps = 120;
  o.image_width = 224;
  o.image_height = 112;
  data::write_kitti_layout(o, dir.string(), scans);
  made[scans] = dir;
  return dir;
}

nlohmann::json no_augment() {
  return {{"flip_x", 0.0}, {"flip_y", 0.0}, {"rotate_z", {0.0, 0.0}}, {"scale", {1.0, 1.0}}};
}

namespace {

nlohmann::json net(const std::string& view) {
  // A 32x120 range image matches the 120 azimuth steps (and keeps the range losses cheap).
  if (view == "range")
    return tiny_backbone("frnet-tiny", {{"num_classes", 0}, {"range", {{"height", 32}, {"width", 120}}}});
  if (view == "voxel") return tiny_backbone("minkunet34-tiny");
  return tiny_backbone("spvcnn34-tiny");
}

}  // namespace

nlohmann::json tiny_cml_config(const std::vector<std::string>& experts, const std::string& strategy, int max_scans) {
  nlohmann::json j;
  j["model"]["embed_dim"] = 16;
  for (const char* v : {"range", "voxel", "point"}) j["model"]["experts"][v]["backbone"] = net(v);
  j["model"]["use_experts"] = experts;
  j["model"]["student"] = {{"name", "voxel"}, {"backbone", net("voxel")}};
  j["model"]["moe"] = {{"strategy", strategy}};
  j["data"]["train"] = {{"root", mixture_dataset().string()}, {"label_map", "synthetic"}, {"max_scans", max_scans}};
  j["cml"] = {{"superpixels", {{"num_segments", 40}}}, {"image", {{"height", 112}, {"width", 224}}}};
  return j;
}

nlohmann::json tiny_sms_config(const std::vector<std::string>& nets, const std::string& strategy, int max_scans) {
  nlohmann::json j;
  for (const char* v : {"range", "voxel", "point"}) j["model"]["nets"][v]["backbone"] = net(v);
  j["model"]["use"] = nets;
  j["model"]["moe"] = {{"strategy", strategy}};
  j["data"]["train"] = {{"root", mixture_dataset().string()},
                       {"label_map", "synthetic"},
                       {"max_scans", max_scans},
                       {"cameras", {"none"}}};
  j["data"]["val"] = j["data"]["train"];
  return j;
}

nlohmann::json tiny_engine_json(int64_t max_steps, double lr) {
  return {{"train",
           {{"max_steps", max_steps}, {"batch_size", 2}, {"num_workers", 0}, {"seed", 5}, {"log_every", 1},
            {"shuffle", false}, {"checkpoint", {{"every", 0}, {"at_end", true}}}}},
          {"optimizer", {{"lr", lr}, {"weight_decay", 0.0}}},
          {"scheduler", {{"type", "constant"}}}};
}

nlohmann::json with_engine(nlohmann::json stage, int64_t max_steps, double lr) {
  config::merge_into(stage, tiny_engine_json(max_steps, lr));
  return stage;
}

stages::EngineConfig engine_of(const nlohmann::json& j) {
  config::ConfigObject root(j, "", "test");
  return stages::EngineConfig::read(root);
}

stages::BatchPlan plan_of(const std::vector<int64_t>& indices, uint64_t seed_base) {
  stages::BatchPlan p;
  for (int64_t i : indices) p.items.push_back({i, seed_base + static_cast<uint64_t>(i)});
  return p;
}

}  // namespace limoe::test

// nuScenes v1.0 JSON tables. The input is the tables of one version folder joined by NUL bytes,
// in the order of kTables below (scripts/fuzz_seeds.sh writes seeds that way); an empty or
// missing part leaves its table absent. NuScenesTables::load reads them, resolves every foreign key, and the
// lookups of its result are walked.
#include <filesystem>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_support.h"
#include "limoe/data/nuscenes_tables.h"

namespace {

const char* const kTables[] = {"sample", "sample_data", "calibrated_sensor", "ego_pose",
                               "sensor", "scene", "lidarseg", "category"};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fs = std::filesystem;
  const std::string dir = limoe::fuzz::scratch_folder() + "/v1.0-fuzz";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::vector<std::string> parts = limoe::fuzz::split_at_nul(data, size, std::size(kTables));
  for (size_t i = 0; i < parts.size(); ++i)
    if (!parts[i].empty())
      limoe::fuzz::write_scratch_file(std::string("v1.0-fuzz/") + kTables[i] + ".json",
                                      reinterpret_cast<const uint8_t*>(parts[i].data()), parts[i].size());
  try {
    const auto tables = limoe::data::NuScenesTables::load(dir);
    for (const auto& sample : tables.samples()) {
      const auto& frames = tables.keyframes(sample.token);
      for (const auto& [channel, token] : frames) {
        const auto& sd = tables.sample_data(token);
        tables.calibrated_sensor(sd.calibrated_sensor_token);
        tables.ego_pose(sd.ego_pose_token);
        tables.sensor_of(sd);
      }
    }
  } catch (const std::runtime_error& e) {
    limoe::fuzz::require_names_source(e, dir);
  }
  return 0;
}

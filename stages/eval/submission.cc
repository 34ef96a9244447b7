// nuScenes submission class ids and meta; the formats infer accepts.
#include "stages/eval/submission.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::stages {
namespace {

int64_t nuscenes_class_id(const std::string& name) {
  for (size_t k = 0; k < kNuScenesLidarsegClasses.size(); ++k)
    if (name == kNuScenesLidarsegClasses[k]) return static_cast<int64_t>(k) + 1;
  return 0;
}

std::string nuscenes_class_list() {
  std::string s;
  for (const char* c : kNuScenesLidarsegClasses) s += (s.empty() ? "" : ", ") + std::string(c);
  return s;
}

}  // namespace

void check_submission_format(const std::string& format, const std::string& option) {
  if (!format.empty() && format != "semantickitti" && format != "nuscenes")
    throw std::invalid_argument(option + " '" + format + "': expected nuscenes or semantickitti");
}

std::vector<int64_t> nuscenes_submission_ids(const std::vector<std::string>& model_classes, const std::string& class_map,
                                             const std::string& checkpoint) {
  std::vector<int64_t> ids;
  if (class_map.empty()) {
    if (model_classes.size() != kNuScenesLidarsegClasses.size())
      throw std::runtime_error(checkpoint + ": the model predicts " + std::to_string(model_classes.size()) +
                               " classes, a nuScenes-lidarseg submission needs the 16 nuScenes classes (" +
                               nuscenes_class_list() + "); pass --submission-classes <map.json> to map its classes");
    for (const auto& c : model_classes) {
      const int64_t id = nuscenes_class_id(c);
      if (id == 0)
        throw std::runtime_error(checkpoint + ": model class '" + c + "' is not a nuScenes-lidarseg class (" +
                                 nuscenes_class_list() + "); pass --submission-classes <map.json> to map it");
      if (std::find(ids.begin(), ids.end(), id) != ids.end())
        throw std::runtime_error(checkpoint + ": model class '" + c + "' appears twice");
      ids.push_back(id);
    }
    return ids;
  }
  if (!std::filesystem::exists(class_map)) throw std::runtime_error(class_map + ": --submission-classes: no such file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(io::read_file(class_map));
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(class_map + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) throw std::runtime_error(class_map + ": expected an object {\"<model class>\": \"<nuScenes class>\"}");
  for (const auto& [key, value] : j.items())
    if (key.rfind("_", 0) != 0 &&
        std::find(model_classes.begin(), model_classes.end(), key) == model_classes.end())
      throw std::runtime_error(class_map + ": key '" + key + "' is not a class of the checkpoint " + checkpoint);
  for (const auto& c : model_classes) {
    if (!j.contains(c) || !j[c].is_string())
      throw std::runtime_error(class_map + ": no nuScenes class for the model class '" + c + "' (checkpoint " +
                               checkpoint + ")");
    const int64_t id = nuscenes_class_id(j[c].get<std::string>());
    if (id == 0)
      throw std::runtime_error(class_map + ": '" + c + "' -> '" + j[c].get<std::string>() +
                               "' is not a nuScenes-lidarseg class (" + nuscenes_class_list() + ")");
    ids.push_back(id);
  }
  return ids;
}

nlohmann::json nuscenes_submission_meta(const SubmissionOptions& o) {
  return {{"meta",
           {{"use_camera", o.use_camera}, {"use_lidar", o.use_lidar}, {"use_radar", o.use_radar}, {"use_map", o.use_map},
            {"use_external", o.use_external}}}};
}

}  // namespace limoe::stages

// Built-in nuScenes scene splits: list files, scene.json/sample.json joins and SLidR's fractions.
#include "limoe/data/nuscenes_splits.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include <nlohmann/json.hpp>

#include "limoe/data/json_records.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/resources.h"

namespace limoe::data {
namespace {

namespace fs = std::filesystem;

bool well_formed_scene_name(const std::string& s) {
  if (s.size() != 10 || s.compare(0, 6, "scene-") != 0) return false;
  return std::all_of(s.begin() + 6, s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

std::string string_field(const nlohmann::json& rec, const char* key, const std::string& file, size_t i) {
  auto it = rec.find(key);
  if (it == rec.end() || !it->is_string())
    throw std::runtime_error(file + ": record " + std::to_string(i) + " has no string \"" + key + "\"");
  return it->get<std::string>();
}

std::string table_text(const std::string& table_dir, const std::string& table, std::string* file) {
  *file = (fs::path(table_dir) / (table + ".json")).string();
  if (!fs::is_regular_file(*file)) throw std::runtime_error(*file + ": table not found");
  return io::read_file(*file);
}

}  // namespace

const std::vector<std::string>& nuscenes_split_names() {
  static const std::vector<std::string> kNames{"train",    "val",      "test", "mini_train", "mini_val",
                                               "slidr_mini_train", "slidr_mini_val"};
  return kNames;
}

bool is_nuscenes_split_name(const std::string& split) {
  const auto& n = nuscenes_split_names();
  return std::find(n.begin(), n.end(), split) != n.end();
}

std::vector<std::string> nuscenes_split_scenes(const std::string& split) {
  if (!is_nuscenes_split_name(split)) {
    std::string known;
    for (const auto& n : nuscenes_split_names()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown nuScenes split '" + split + "' (built in: " + known + ")");
  }
  const std::string file = io::find_resource_file(io::resource_dirs("splits/nuscenes", "LIMOE_SPLITS_DIR"),
                                                  {split + ".txt"}, "nuScenes split list " + split + ".txt");
  std::istringstream in(io::read_file(file));
  std::vector<std::string> names;
  std::unordered_set<std::string> seen;
  std::string line;
  for (size_t no = 1; std::getline(in, line); ++no) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (!well_formed_scene_name(line))
      throw std::runtime_error(file + ":" + std::to_string(no) + ": '" + line + "' is not a scene name (scene-NNNN)");
    if (!seen.insert(line).second) throw std::runtime_error(file + ":" + std::to_string(no) + ": " + line + " listed twice");
    names.push_back(line);
  }
  if (names.empty()) throw std::runtime_error(file + ": lists no scene");
  return names;
}

std::string find_nuscenes_version(const std::string& root) {
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(root))
    if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) found.push_back(e.path().filename().string());
  std::sort(found.begin(), found.end());
  if (found.size() == 1) return found[0];
  if (found.empty()) throw std::runtime_error(root + ": no v1.0-* table folder found");
  std::string all;
  for (const auto& f : found) all += " " + f;
  throw std::runtime_error(root + ": several table folders (" + all + " ); choose one with --version");
}

std::vector<NuSceneRecord> read_nuscenes_scenes(const std::string& table_dir) {
  std::string file;
  const std::string text = table_text(table_dir, "scene", &file);
  std::vector<NuSceneRecord> out;
  for_each_json_record(text, file, [&](const nlohmann::json& rec, size_t i) {
    out.push_back({string_field(rec, "token", file, i), string_field(rec, "name", file, i)});
  });
  return out;
}

std::vector<std::string> nuscenes_samples_in_scenes(const std::string& table_dir,
                                                    const std::vector<std::string>& scene_names) {
  const std::unordered_set<std::string> wanted(scene_names.begin(), scene_names.end());
  std::unordered_set<std::string> tokens;
  for (const auto& s : read_nuscenes_scenes(table_dir))
    if (wanted.count(s.name)) tokens.insert(s.token);
  std::string file;
  const std::string text = table_text(table_dir, "sample", &file);
  std::vector<std::string> out;
  for_each_json_record(text, file, [&](const nlohmann::json& rec, size_t i) {
    if (tokens.count(string_field(rec, "scene_token", file, i))) out.push_back(string_field(rec, "token", file, i));
  });
  return out;
}

std::vector<std::string> slidr_scene_fraction(const std::vector<std::string>& scenes, double percent) {
  if (!(percent > 0.0 && percent <= 100.0))
    throw std::invalid_argument("label fraction: percent must be in (0, 100], got " + std::to_string(percent));
  const double step = std::max(1.0, std::round(100.0 / percent));
  const size_t k = step >= static_cast<double>(scenes.size()) ? std::max<size_t>(scenes.size(), 1)
                                                               : static_cast<size_t>(step);
  std::vector<std::string> out;
  for (size_t i = k; i <= scenes.size(); i += k) out.push_back(scenes[i - 1]);
  return out;
}

}  // namespace limoe::data

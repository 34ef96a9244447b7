// label_fraction(): SLidR's label-efficient subsets of a KITTI or nuScenes root.
#include "limoe/data/fraction_splits.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <unordered_set>

#include "limoe/data/nuscenes_splits.h"
#include "limoe/data/splits.h"

namespace limoe::data {
namespace {

namespace fs = std::filesystem;

bool looks_like_nuscenes_root(const DatasetSpec& spec) {
  if (spec.layout != "auto") return spec.layout == "nuscenes";
  if (fs::is_directory(fs::path(spec.root) / "sequences")) return false;
  for (const auto& e : fs::directory_iterator(spec.root))
    if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) return true;
  return false;
}

FractionSplit nuscenes_fraction(const DatasetSpec& spec, const std::string& split, double percent) {
  const std::string version = spec.version.empty() ? find_nuscenes_version(spec.root) : spec.version;
  const std::string table_dir = (fs::path(spec.root) / version).string();
  std::vector<std::string> in_split;  // scene.json order, as SLidR walks nusc.scene
  {
    std::unordered_set<std::string> wanted;
    if (split != "all") {
      const auto names = nuscenes_split_scenes(split);
      wanted.insert(names.begin(), names.end());
    }
    for (const auto& s : read_nuscenes_scenes(table_dir))
      if (split == "all" || wanted.count(s.name)) in_split.push_back(s.name);
  }
  if (in_split.empty())
    throw std::runtime_error(table_dir + ": scene.json holds no scene of the nuScenes " + split + " split");
  FractionSplit out;
  out.scenes_total = in_split.size();
  const std::vector<std::string> kept = slidr_scene_fraction(in_split, percent);
  out.scenes_kept = kept.size();
  out.total = nuscenes_samples_in_scenes(table_dir, in_split).size();
  out.ids = nuscenes_samples_in_scenes(table_dir, kept);
  if (out.ids.empty())
    throw std::runtime_error(table_dir + ": the " + std::to_string(kept.size()) + " scene(s) kept of split " + split +
                             " have no sample in sample.json");
  return out;
}

}  // namespace

FractionSplit label_fraction(const DatasetSpec& spec, const std::string& split, double percent) {
  if (!fs::is_directory(spec.root)) throw std::runtime_error(spec.root + ": dataset folder not found");
  if (looks_like_nuscenes_root(spec)) return nuscenes_fraction(spec, split, percent);
  DatasetSpec s = spec;
  s.cameras = {"none"};
  s.load_images = false;
  s.load_labels = false;
  if (split != "all") {
    s.sequences = kitti_split_sequences(split);
    if (s.sequences.empty())
      throw std::invalid_argument(spec.root + ": split '" + split + "' is not a SemanticKITTI split (all, train, val, test)");
    std::vector<std::string> present;
    for (const auto& q : s.sequences)
      if (fs::is_directory(fs::path(spec.root) / "sequences" / q)) present.push_back(q);
    if (present.empty()) throw std::runtime_error(spec.root + ": no sequence of the " + split + " split is present");
    s.sequences = present;
  }
  std::vector<std::string> ids = open_dataset(s)->ids();
  if (ids.empty()) throw std::runtime_error(spec.root + ": split " + split + " holds no scan");
  std::sort(ids.begin(), ids.end());
  FractionSplit out;
  out.total = ids.size();
  out.ids = uniform_split(ids, percent);
  return out;
}

}  // namespace limoe::data

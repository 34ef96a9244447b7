// Flat SemanticKITTI-C folders: velodyne/*.bin beside labels/*.label, sorted by file stem.
#include "limoe/data/kitti_flat_reader.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "limoe/data/kitti_reader.h"
#include "limoe/data/point_file.h"

namespace limoe::data {
namespace {
namespace fs = std::filesystem;

class FlatKittiDataset : public Dataset {
 public:
  FlatKittiDataset(const std::string& root, const std::string& label_map) : root_(root) {
    map_ = LabelMap::load(label_map.empty() ? "semantickitti" : label_map);
    for (int64_t raw : {21, 22, 23, 41, 42, 43}) map_.raw_to_train.emplace(raw, map_.ignore_index());
    for (const auto& e : fs::directory_iterator(fs::path(root) / "velodyne"))
      if (e.is_regular_file() && e.path().extension() == ".bin") stems_.push_back(e.path().stem().string());
    std::sort(stems_.begin(), stems_.end());
    for (const auto& s : stems_)
      if (!fs::exists(label_path(s))) throw std::runtime_error(label_path(s) + ": label file not found");
  }
  size_t size() const override { return stems_.size(); }
  std::string id(size_t i) const override { return stems_.at(i); }
  Scan get(size_t i) const override {
    Scan s = read_kitti_scan((fs::path(root_) / "velodyne" / (stems_.at(i) + ".bin")).string());
    s.id = stems_[i];
    s.labels = map_.map(read_semantic_kitti_labels(label_path(stems_[i]), s.num_points()), label_path(stems_[i]));
    return s;
  }
  const LabelMap& label_map() const override { return map_; }
  std::string layout() const override { return "kitti-flat"; }

 private:
  std::string label_path(const std::string& stem) const {
    return (fs::path(root_) / "labels" / (stem + ".label")).string();
  }
  std::string root_;
  LabelMap map_;
  std::vector<std::string> stems_;
};

}  // namespace

bool is_flat_kitti_layout(const std::string& root) {
  return fs::is_directory(fs::path(root) / "velodyne") && !fs::is_directory(fs::path(root) / "sequences");
}

std::unique_ptr<Dataset> open_flat_kitti(const std::string& root, const std::string& label_map) {
  return std::make_unique<FlatKittiDataset>(root, label_map);
}

}  // namespace limoe::data

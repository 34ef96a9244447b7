// open_dataset(): layout detection and thin adapters over the two readers.
#include "limoe/data/dataset.h"

#include <filesystem>
#include <stdexcept>

#include "limoe/data/kitti_reader.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/nuscenes_splits.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/json_text.h"

#include <nlohmann/json.hpp>

namespace limoe::data {
namespace {

namespace fs = std::filesystem;

// A layout's reader (KittiDataset, NuScenesDataset) behind the Dataset interface.
template <typename Reader>
class ReaderAdapter : public Dataset {
 public:
  template <typename Options>
  ReaderAdapter(Options o, std::string layout) : ds_(std::move(o)), layout_(std::move(layout)) {}
  size_t size() const override { return ds_.size(); }
  std::string id(size_t i) const override { return ds_.id(i); }
  Scan get(size_t i) const override { return ds_.get(i); }
  const LabelMap& label_map() const override { return ds_.label_map(); }
  std::string layout() const override { return layout_; }
  std::optional<size_t> neighbour(size_t i, int64_t step) const override { return ds_.neighbour(i, step); }
  MultiSweep sweeps(size_t i, int64_t count) const override { return ds_.sweeps(i, count); }

 private:
  Reader ds_;
  std::string layout_;
};

// <root>/dataset.json (written by `limoe_train generate`), or an empty object.
nlohmann::json read_manifest(const fs::path& root) {
  const fs::path manifest = root / kDatasetManifest;
  if (!fs::exists(manifest)) return nlohmann::json::object();
  const nlohmann::json j = io::read_json_file(manifest.string());
  if (!j.is_object() || (j.contains("label_map") && !j["label_map"].is_string()) ||
      (j.contains("camera_channels") && !j["camera_channels"].is_array()))
    throw std::runtime_error(manifest.string() +
                             ": expected an object with a string \"label_map\" and a list \"camera_channels\"");
  return j;
}

}  // namespace

std::optional<size_t> Dataset::neighbour(size_t, int64_t) const { return std::nullopt; }

MultiSweep Dataset::sweeps(size_t i, int64_t count) const {
  if (count < 0) throw std::invalid_argument("Dataset::sweeps: count must be >= 0, got " + std::to_string(count));
  const Scan s = get(i);
  return merge_sweeps(s.points, s.source, {});
}

std::vector<std::string> Dataset::ids() const {
  std::vector<std::string> out;
  out.reserve(size());
  for (size_t i = 0; i < size(); ++i) out.push_back(id(i));
  return out;
}

std::unique_ptr<Dataset> open_dataset(const DatasetSpec& spec) {
  const fs::path root(spec.root);
  if (!fs::is_directory(root)) throw std::runtime_error(spec.root + ": dataset folder not found");
  std::string layout = spec.layout;
  if (layout == "auto") {
    if (fs::is_directory(root / "sequences")) {
      layout = "kitti";
    } else {
      for (const auto& e : fs::directory_iterator(root))
        if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) layout = "nuscenes";
    }
    if (layout == "auto")
      throw std::runtime_error(spec.root + ": cannot tell the layout (neither sequences/ nor v1.0-*/ inside); "
                               "pass --layout kitti|nuscenes");
  }
  const bool no_cameras = spec.cameras.size() == 1 && spec.cameras[0] == "none";
  const nlohmann::json manifest = read_manifest(root);
  const std::string manifest_map = manifest.value("label_map", "");
  if (layout == "kitti") {
    KittiOptions o;
    o.root = spec.root;
    o.sequences = spec.sequences;
    o.label_dir = spec.label_dir;
    o.label_map = !spec.label_map.empty() ? spec.label_map : !manifest_map.empty() ? manifest_map : "semantickitti";
    o.load_labels = spec.load_labels;
    o.load_images = spec.load_images;
    if (no_cameras) o.cameras.clear();
    else if (!spec.cameras.empty()) o.cameras = spec.cameras;
    return std::make_unique<ReaderAdapter<KittiDataset>>(std::move(o), "kitti");
  }
  if (layout == "nuscenes") {
    NuScenesOptions o;
    o.root = spec.root;
    o.version = spec.version.empty() ? find_nuscenes_version(spec.root) : spec.version;
    o.label_map = !spec.label_map.empty() ? spec.label_map : !manifest_map.empty() ? manifest_map : "nuscenes";
    o.load_labels = spec.load_labels;
    o.load_images = spec.load_images;
    if (no_cameras) o.cameras.clear();
    else if (!spec.cameras.empty()) o.cameras = spec.cameras;
    else if (manifest.contains("camera_channels")) o.cameras = manifest["camera_channels"].get<std::vector<std::string>>();
    return std::make_unique<ReaderAdapter<NuScenesDataset>>(std::move(o), "nuscenes");
  }
  throw std::invalid_argument("open_dataset: unknown layout '" + layout + "' (auto, kitti, nuscenes)");
}

}  // namespace limoe::data

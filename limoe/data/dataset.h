// One interface over every dataset layout (SemanticKITTI-like, nuScenes, synthetic on disk), and
// opening a dataset folder by detecting its layout. Not for: format details (the readers).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "limoe/data/label_map.h"
#include "limoe/data/scan.h"

namespace limoe::data {

class Dataset {
 public:
  virtual ~Dataset() = default;
  virtual size_t size() const = 0;
  virtual std::string id(size_t i) const = 0;
  virtual Scan get(size_t i) const = 0;
  virtual const LabelMap& label_map() const = 0;
  virtual std::string layout() const = 0;  // "kitti" or "nuscenes"
  std::vector<std::string> ids() const;
};

// Optional file at a dataset root: {"label_map": "<name or path>", ...}; `generate` writes it so
// that a synthetic dataset opens with its own label map.
inline constexpr const char* kDatasetManifest = "dataset.json";

struct DatasetSpec {
  std::string root;
  std::string layout = "auto";      // auto | kitti | nuscenes
  std::string label_map;            // "" = <root>/dataset.json's, else the layout's default
  std::vector<std::string> sequences;  // kitti only; empty = all
  std::string label_dir = "labels";    // kitti only
  std::string version = "";            // nuscenes only; "" = the only v1.0-* folder present
  std::vector<std::string> cameras;    // empty = the layout's default; {"none"} = no cameras
  bool load_images = true;
  bool load_labels = true;
};

// Detects the layout when spec.layout == "auto" (a `sequences/` folder: kitti; a `v1.0-*` folder:
// nuscenes) and opens it; throws naming the folder when neither is found.
std::unique_ptr<Dataset> open_dataset(const DatasetSpec& spec);

}  // namespace limoe::data

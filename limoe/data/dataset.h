// One interface over every dataset layout (SemanticKITTI-like, nuScenes, synthetic on disk), and
// opening a dataset folder by detecting its layout. Not for: format details (the readers).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "limoe/data/label_map.h"
#include "limoe/data/scan.h"
#include "limoe/data/sweeps.h"

namespace limoe::data {

class Dataset {
 public:
  virtual ~Dataset() = default;
  virtual size_t size() const = 0;
  virtual std::string id(size_t i) const = 0;
  virtual Scan get(size_t i) const = 0;
  virtual const LabelMap& label_map() const = 0;
  virtual std::string layout() const = 0;  // "kitti" or "nuscenes"

  // Temporal access (docs/architecture.md §12). The index of the scan `step` frames after scan i
  // in the same sequence or scene (negative: before); nullopt past either end, or when the layout
  // knows no order.
  virtual std::optional<size_t> neighbour(size_t i, int64_t step) const;
  // Scan i's points with up to `count` earlier sweeps merged into its LiDAR frame (ego motion
  // compensated, per-point time lag). Fewer are merged when fewer exist (sweeps_used says how
  // many); this default merges none. Throws naming the file for a missing sweep or pose file.
  virtual MultiSweep sweeps(size_t i, int64_t count) const;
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

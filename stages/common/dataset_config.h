// The "data.<part>" block every stage-1 / probe config shares: a limoe::data::DatasetSpec plus
// the subset of its scans a run uses (a label fraction, a split file, a cap), opened once.
// Not for: reading any format (limoe/data readers) or building batches (each task does that).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"
#include "limoe/data/dataset.h"

namespace limoe::stages {

// {"root", "layout", "label_map", "sequences", "label_dir", "version", "cameras", "load_images",
//  "load_labels"}: the DatasetSpec fields one to one; then the subset, applied in this order:
//  "split": a built-in split by name (SemanticKITTI train / val / test sequences, the nuScenes
//  scene splits of limoe/data/nuscenes_splits.h, or "all"), with "percent" drawn as SLidR draws
//  it (limoe/data/fraction_splits.h: every k-th scene on nuScenes); or "split_file": ids to keep
//  (limoe/data/splits.h) with "percent": every k-th listed scan (uniform_split); without either,
//  "percent" takes every k-th scan of the dataset (100 = all). Then "max_scans": the first n of
//  what is left (0 = all). "split" and "split_file" exclude each other. "sweeps": N earlier
//  sweeps merged into every scan (0 = none).
struct DataSourceConfig {
  data::DatasetSpec spec;
  std::string split;
  std::string split_file;
  double percent = 100.0;
  int64_t max_scans = 0;
  // Earlier sweeps merged into each scan (limoe/data/multi_sweep_scan.h: ego-motion compensated,
  // a time-lag fifth column, sweep points labelled ignore); 0 = the key frame alone.
  int64_t sweeps = 0;
  std::string key_path = "data";  // e.g. "data.train", for messages
  std::string source;             // the config file, for messages

  static DataSourceConfig read(config::ConfigObject obj);
};

// The backbone's in_channels (its JSON "in_channels", default 4) must be the input's column count
// with `data.sweeps` (4, or 5 with the time lag): throws naming `backbone_path` and the data key.
void check_sweep_channels(const nlohmann::json& backbone, const std::string& backbone_path, const DataSourceConfig& data);

// A stage that takes no multi-sweep input (stage 1, CML): throws naming <key_path>.sweeps when set.
void refuse_sweeps(const DataSourceConfig& data, const std::string& stage);

// What a stage does with "data.val": reads it (absent or null = none); accepts it unread (stage 1
// validates nothing, but a dataset base shared with the later stages may name one); or refuses it
// (an unknown key).
enum class ValData { kRead, kIgnore, kRefuse };

// A stage config's "data" block: "train" (required) and "val" as `val` says.
struct DataParts {
  DataSourceConfig train;
  std::optional<DataSourceConfig> val;

  static DataParts read(config::ConfigObject& root, ValData val);
};

// A dataset and the rows of it a run uses. get() is const and may be called from several loader
// threads at once (the readers are).
class DataSource {
 public:
  explicit DataSource(const DataSourceConfig& cfg);

  int64_t size() const { return static_cast<int64_t>(rows_.size()); }
  data::Scan get(int64_t i) const;
  std::string id(int64_t i) const;
  // The dataset row behind selected scan i (neighbours and sweeps are asked of the dataset).
  size_t row(int64_t i) const;
  const data::LabelMap& label_map() const { return dataset_->label_map(); }
  const data::Dataset& dataset() const { return *dataset_; }
  const DataSourceConfig& config() const { return cfg_; }

 private:
  DataSourceConfig cfg_;
  std::unique_ptr<data::Dataset> dataset_;
  std::vector<size_t> rows_;
};

}  // namespace limoe::stages

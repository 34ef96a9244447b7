// DataSourceConfig::read and the subset selection of DataSource.
#include "stages/common/dataset_config.h"

#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include "limoe/data/fraction_splits.h"
#include "limoe/data/multi_sweep_scan.h"
#include "limoe/data/nuscenes_splits.h"
#include "limoe/data/splits.h"

namespace limoe::stages {

DataSourceConfig DataSourceConfig::read(config::ConfigObject obj) {
  DataSourceConfig c;
  c.key_path = obj.path();
  c.source = obj.source();
  auto& s = c.spec;
  s.root = obj.require<std::string>("root");
  s.layout = obj.get<std::string>("layout", s.layout);
  s.label_map = obj.get<std::string>("label_map", s.label_map);
  s.sequences = obj.get<std::vector<std::string>>("sequences", s.sequences);
  s.label_dir = obj.get<std::string>("label_dir", s.label_dir);
  s.version = obj.get<std::string>("version", s.version);
  s.cameras = obj.get<std::vector<std::string>>("cameras", s.cameras);
  s.load_images = obj.get<bool>("load_images", s.load_images);
  s.load_labels = obj.get<bool>("load_labels", s.load_labels);
  if (s.layout != "auto" && s.layout != "kitti" && s.layout != "nuscenes")
    obj.fail("layout", "must be auto, kitti or nuscenes, got '" + s.layout + "'");
  c.split = obj.get<std::string>("split", c.split);
  c.split_file = obj.get<std::string>("split_file", c.split_file);
  if (!c.split.empty() && !c.split_file.empty())
    obj.fail("split", "and split_file exclude each other (give the built-in split name or a file of ids)");
  if (!c.split.empty() && c.split != "all" && data::kitti_split_sequences(c.split).empty() &&
      !data::is_nuscenes_split_name(c.split))
    obj.fail("split", "'" + c.split + "' is none of all, train, val, test, mini_train, mini_val, slidr_mini_train, "
                      "slidr_mini_val");
  c.percent = obj.get<double>("percent", c.percent);
  c.max_scans = obj.get<int64_t>("max_scans", c.max_scans);
  if (!(c.percent > 0 && c.percent <= 100)) obj.fail("percent", "must be in (0, 100]");
  if (c.max_scans < 0) obj.fail("max_scans", "must be >= 0");
  c.sweeps = obj.get<int64_t>("sweeps", c.sweeps);
  if (c.sweeps < 0 || c.sweeps > 30) obj.fail("sweeps", "must be in [0, 30] (0: the key frame alone; nuScenes: 10)");
  obj.finish();
  return c;
}

void check_sweep_channels(const nlohmann::json& backbone, const std::string& backbone_path, const DataSourceConfig& data) {
  const int64_t want = data::multi_sweep_columns(data.sweeps);
  const int64_t have = backbone.is_object() && backbone.contains("in_channels") && backbone["in_channels"].is_number_integer()
                           ? backbone["in_channels"].get<int64_t>()
                           : 4;
  if (have == want) return;
  const std::string where = data.source.empty() ? std::string() : data.source + ": ";
  throw std::runtime_error(where + backbone_path + ".in_channels is " + std::to_string(have) + " but " + data.key_path +
                           ".sweeps = " + std::to_string(data.sweeps) + " gives " + std::to_string(want) +
                           " point columns (x, y, z, intensity" + (data.sweeps > 0 ? ", time lag" : "") + "); set " +
                           backbone_path + ".in_channels to " + std::to_string(want));
}

void refuse_sweeps(const DataSourceConfig& data, const std::string& stage) {
  if (data.sweeps == 0) return;
  const std::string where = data.source.empty() ? std::string() : data.source + ": ";
  throw std::runtime_error(where + data.key_path + ".sweeps: " + stage + " takes single-sweep input (multi-sweep input "
                           "is for probe, finetune, sms, eval and infer; stage 1's dense clouds are "
                           "pretrain.superflow.sweeps)");
}

DataParts DataParts::read(config::ConfigObject& root, ValData val) {
  DataParts d;
  auto data = root.object("data");
  d.train = DataSourceConfig::read(data.object("train"));
  if (val == ValData::kRead && data.has("val") && !data.raw("val").is_null())
    d.val = DataSourceConfig::read(data.object("val"));
  if (val == ValData::kIgnore && data.has("val")) data.raw("val");
  data.finish();
  return d;
}

DataSource::DataSource(const DataSourceConfig& cfg) : cfg_(cfg), dataset_(data::open_dataset(cfg.spec)) {
  const std::vector<std::string> all = dataset_->ids();
  std::unordered_map<std::string, size_t> row_of;
  for (size_t i = 0; i < all.size(); ++i) row_of.emplace(all[i], i);
  std::vector<std::string> ids = all;
  const std::string where = (cfg_.source.empty() ? std::string() : cfg_.source + ": ") + cfg_.key_path;
  bool percent_applied = false;
  if (!cfg_.split.empty()) {
    try {
      ids = data::label_fraction(cfg_.spec, cfg_.split, cfg_.percent).ids;
    } catch (const std::exception& e) {
      throw std::runtime_error(where + ".split (" + cfg_.split + "): " + e.what());
    }
    percent_applied = true;
    for (const auto& id : ids)
      if (!row_of.count(id))
        throw std::runtime_error(where + ".split (" + cfg_.split + "): scan '" + id + "' of the split is not among " +
                                 "the dataset's scans at " + cfg_.spec.root + " (check .sequences / .version)");
  } else if (!cfg_.split_file.empty()) {
    ids = data::read_split_file(cfg_.split_file);
    for (const auto& id : ids)
      if (!row_of.count(id))
        throw std::runtime_error(cfg_.split_file + ": scan '" + id + "' is not in the dataset at " + cfg_.spec.root);
  }
  if (all.empty()) {
    std::string seqs;
    for (const auto& q : cfg_.spec.sequences) seqs += (seqs.empty() ? "" : " ") + q;
    throw std::runtime_error(where + ": the dataset at " + cfg_.spec.root + " holds no scans" +
                             (seqs.empty() ? std::string() : " in sequences " + seqs) +
                             " (check " + cfg_.key_path + ".root, .sequences and .layout)");
  }
  if (ids.empty())
    throw std::runtime_error(where + ".split_file: " + cfg_.split_file + " lists no scan (the dataset holds " +
                             std::to_string(all.size()) + ")");
  const size_t listed = ids.size();
  if (cfg_.percent < 100.0 && !percent_applied) ids = data::uniform_split(ids, cfg_.percent);
  if (ids.empty())
    throw std::runtime_error(where + ".percent: " + std::to_string(cfg_.percent) + " % of " + std::to_string(listed) +
                             " scans selects no scan; allowed: (0, 100]");
  if (cfg_.max_scans > 0 && static_cast<int64_t>(ids.size()) > cfg_.max_scans)
    ids.resize(static_cast<size_t>(cfg_.max_scans));
  rows_.reserve(ids.size());
  for (const auto& id : ids) rows_.push_back(row_of.at(id));
  if (rows_.empty()) throw std::runtime_error(where + ": no scans selected from " + cfg_.spec.root);
}

data::Scan DataSource::get(int64_t i) const {
  if (i < 0 || i >= size())
    throw std::out_of_range(cfg_.spec.root + ": scan " + std::to_string(i) + " outside [0, " + std::to_string(size()) + ")");
  const size_t row = rows_[static_cast<size_t>(i)];
  if (cfg_.sweeps > 0) return data::with_earlier_sweeps(*dataset_, row, cfg_.sweeps, label_map().num_classes()).scan;
  return dataset_->get(row);
}

std::string DataSource::id(int64_t i) const { return dataset_->id(rows_.at(static_cast<size_t>(i))); }

size_t DataSource::row(int64_t i) const {
  if (i < 0 || i >= size())
    throw std::out_of_range(cfg_.spec.root + ": scan " + std::to_string(i) + " outside [0, " + std::to_string(size()) + ")");
  return rows_[static_cast<size_t>(i)];
}

}  // namespace limoe::stages

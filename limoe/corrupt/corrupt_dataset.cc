// Corrupted-dataset writer: read once, corrupt in every setting, write .bin/.label atomically.
#include "limoe/corrupt/corrupt_dataset.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "limoe/corrupt/corrupt_nuscenes.h"
#include "limoe/corrupt/corruption_registry.h"
#include "limoe/corrupt/laser_calibration.h"
#include "limoe/corrupt/random.h"
#include "limoe/data/dataset.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/io/atomic_file.h"

namespace limoe::corrupt {
namespace fs = std::filesystem;

int64_t ignore_raw_label(const data::LabelMap& labels) {
  int64_t best = std::numeric_limits<int64_t>::max();
  for (const auto& [raw, train] : labels.raw_to_train)
    if (train == labels.ignore_index() && raw < best) best = raw;
  if (best == std::numeric_limits<int64_t>::max())
    throw std::runtime_error("label map '" + labels.name + "' (" + labels.path +
                             ") maps no raw id to ignore; cannot write corrupted points");
  return best;
}

uint64_t scan_seed(uint64_t seed, const std::string& corruption, Severity severity, const std::string& scan_id) {
  uint64_t s = mix_seed(seed, hash_string(corruption));
  s = mix_seed(s, static_cast<uint64_t>(severity) + 1);
  return mix_seed(s, hash_string(scan_id));
}

std::string setting_root(const std::string& output_root, const std::string& corruption, Severity severity) {
  return (fs::path(output_root) / corruption / severity_name(severity)).string();
}

std::string input_label_map(const CorruptOptions& options, const std::string& layout_default) {
  if (!options.label_map.empty()) return options.label_map;
  const fs::path manifest = fs::path(options.input_root) / data::kDatasetManifest;
  if (fs::exists(manifest)) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(io::read_file(manifest.string()));
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(manifest.string() + ": invalid JSON: " + e.what());
    }
    if (j.is_object() && j.contains("label_map") && j["label_map"].is_string()) return j["label_map"].get<std::string>();
  }
  return layout_default;
}

bool is_nuscenes_input(const CorruptOptions& options) {
  if (options.layout == "nuscenes") return true;
  if (options.layout == "kitti") return false;
  if (options.layout != "auto")
    throw std::invalid_argument("corrupt: layout '" + options.layout + "' is none of auto, kitti, nuscenes");
  const fs::path root(options.input_root);
  if (!fs::is_directory(root) || fs::is_directory(root / "sequences")) return false;
  for (const auto& e : fs::directory_iterator(root))
    if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) return true;
  return false;
}

CorruptSummary write_corrupted_dataset(const CorruptOptions& options) {
  if (is_nuscenes_input(options)) return write_corrupted_nuscenes(options);
  if (options.output_root.empty()) throw std::invalid_argument("corrupt: output folder is empty");
  if (fs::exists(options.input_root) && fs::exists(options.output_root) &&
      fs::equivalent(options.input_root, options.output_root))
    throw std::invalid_argument("corrupt: output folder " + options.output_root + " is the input folder");
  const std::vector<std::string> names = options.corruptions.empty() ? corruption_names() : options.corruptions;
  for (const auto& name : names) find_corruption(name);  // reject unknown names before any work
  const std::vector<Severity> severities = options.severities.empty() ? all_severities() : options.severities;

  data::KittiOptions ko;
  ko.root = options.input_root;
  ko.sequences = options.sequences;
  ko.velodyne_dir = options.velodyne_dir;
  ko.label_dir = options.label_dir;
  ko.label_map = input_label_map(options, "semantickitti");
  ko.load_labels = true;
  ko.cameras = {};
  ko.load_images = false;
  const data::KittiDataset dataset(ko);
  auto labels = std::make_shared<const data::LabelMap>(dataset.label_map());
  const int64_t ignore_raw = ignore_raw_label(*labels);

  CorruptionContext context = options.benchmark == Benchmark::kNuScenesC ? CorruptionContext::nuscenes(labels)
                                                                          : CorruptionContext::semantickitti(labels);
  context.num_rings = options.num_rings;
  if (!options.laser_calibration.empty())
    context.laser_calibration = std::make_shared<const LaserCalibration>(read_laser_calibration(options.laser_calibration));

  const int64_t total = options.max_scans < 0 ? static_cast<int64_t>(dataset.size())
                                              : std::min<int64_t>(options.max_scans, static_cast<int64_t>(dataset.size()));
  CorruptSummary summary;
  summary.scans = total;
  summary.ignore_raw_id = ignore_raw;
  for (const auto& name : names)
    for (Severity s : severities) summary.settings.push_back({name, s, 0, 0, 0, 0});

  // Manifest first: it says what the folder is meant to contain even if the run is interrupted.
  {
    nlohmann::json m;
    m["format"] = "limoe corrupted dataset (SemanticKITTI-C layout)";
    m["layout"] = "kitti";
    m["input_root"] = options.input_root;
    m["sequences"] = options.sequences;
    m["velodyne_dir"] = options.velodyne_dir;
    m["label_dir"] = options.label_dir;
    m["benchmark"] = benchmark_name(options.benchmark);
    m["seed"] = options.seed;
    m["label_map"] = labels->name;
    m["label_map_path"] = labels->path;  // for maps that are not found by name
    m["ignore_raw_id"] = ignore_raw;
    m["laser_calibration"] = options.laser_calibration;
    m["scans"] = total;
    nlohmann::json settings = nlohmann::json::array();
    for (const auto& name : names)
      for (Severity s : severities)
        settings.push_back({{"corruption", name},
                            {"severity", severity_name(s)},
                            {"parameters", describe_setting(name, s, options.benchmark)},
                            {"root", setting_root(options.output_root, name, s)}});
    m["settings"] = settings;
    io::write_text_atomically((fs::path(options.output_root) / "corruptions.json").string(), m.dump(2) + "\n");
  }

  std::mutex mutex;  // guards summary and progress
  std::atomic<int64_t> next{0}, done{0};
  std::exception_ptr failure;
  std::atomic<bool> failed{false};
  const auto work = [&]() {
    std::vector<SettingSummary> local(summary.settings.size());
    try {
      for (int64_t i = next++; i < total && !failed; i = next++) {
        const std::string id = dataset.id(static_cast<size_t>(i));
        const std::string seq = id.substr(0, id.find('/'));
        const std::string stem = id.substr(id.find('/') + 1);
        const std::string label_path =
            (fs::path(options.input_root) / "sequences" / seq / options.label_dir / (stem + ".label")).string();
        data::Scan scan;
        at::Tensor raw;  // [N] int64 raw semantic ids
        bool loaded = false;
        size_t k = 0;
        for (const auto& name : names) {
          for (Severity s : severities) {
            SettingSummary& st = local[k++];
            const fs::path dir = fs::path(setting_root(options.output_root, name, s)) / "sequences" / seq;
            const std::string bin_out = (dir / "velodyne" / (stem + ".bin")).string();
            const std::string label_out = (dir / "labels" / (stem + ".label")).string();
            if (options.skip_existing && fs::exists(bin_out) && fs::exists(label_out)) continue;
            if (!loaded) {
              scan = dataset.get(static_cast<size_t>(i));
              raw = data::read_semantic_kitti_labels(label_path, scan.num_points());
              loaded = true;
            }
            const TrackedScan t = apply_corruption_tracked(name, scan, s, scan_seed(options.seed, name, s, id), context);
            const int64_t m = t.scan.num_points();
            const at::Tensor points = t.scan.points.contiguous();
            std::vector<uint32_t> out_labels(static_cast<size_t>(m));
            const int64_t* src = t.source.data_ptr<int64_t>();
            const bool* mv = t.moved.data_ptr<bool>();
            const int64_t* r = raw.data_ptr<int64_t>();
            int64_t relabelled = 0;
            for (int64_t j = 0; j < m; ++j) {
              out_labels[static_cast<size_t>(j)] = static_cast<uint32_t>(mv[j] ? ignore_raw : r[src[j]]);
              relabelled += mv[j] ? 1 : 0;
            }
            io::write_file_atomically(bin_out, [&](std::ostream& os) {
              os.write(reinterpret_cast<const char*>(points.data_ptr<float>()),
                       static_cast<std::streamsize>(m * 4 * sizeof(float)));
            });
            io::write_file_atomically(label_out, [&](std::ostream& os) {
              os.write(reinterpret_cast<const char*>(out_labels.data()),
                       static_cast<std::streamsize>(out_labels.size() * sizeof(uint32_t)));
            });
            st.scans += 1;
            st.points_in += scan.num_points();
            st.points_out += m;
            st.points_relabelled += relabelled;
          }
        }
        const int64_t finished = ++done;
        if (options.progress) {
          std::lock_guard<std::mutex> lock(mutex);
          options.progress(CorruptProgress{finished, total, id});
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!failure) failure = std::current_exception();
      failed = true;
    }
    std::lock_guard<std::mutex> lock(mutex);
    for (size_t k = 0; k < local.size(); ++k) {
      summary.settings[k].scans += local[k].scans;
      summary.settings[k].points_in += local[k].points_in;
      summary.settings[k].points_out += local[k].points_out;
      summary.settings[k].points_relabelled += local[k].points_relabelled;
    }
  };
  const int64_t threads = std::max<int64_t>(1, std::min<int64_t>(options.threads, std::max<int64_t>(total, 1)));
  std::vector<std::thread> pool;
  for (int64_t t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (failure) std::rethrow_exception(failure);
  return summary;
}

}  // namespace limoe::corrupt

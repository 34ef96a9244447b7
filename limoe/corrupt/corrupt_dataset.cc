// Corrupted-dataset writer: read once, corrupt in every setting, write .bin/.label atomically.
#include "limoe/corrupt/corrupt_dataset.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <limits>
#include <memory>
#include <stdexcept>

#include "limoe/corrupt/corrupt_loop.h"
#include "limoe/corrupt/corrupt_nuscenes.h"
#include "limoe/corrupt/random.h"
#include "limoe/data/dataset.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/json_text.h"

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
    const nlohmann::json j = io::read_json_file(manifest.string());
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
  const CorruptSettings settings = checked_settings(options);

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
  const CorruptionContext context = run_context(options, labels);
  const int64_t total = scans_to_corrupt(options, dataset.size());

  // Manifest first: it says what the folder is meant to contain even if the run is interrupted.
  nlohmann::json m = manifest_common(options, settings, *labels, ignore_raw, total);
  m["format"] = "limoe corrupted dataset (SemanticKITTI-C layout)";
  m["layout"] = "kitti";
  m["sequences"] = options.sequences;
  m["velodyne_dir"] = options.velodyne_dir;
  m["label_dir"] = options.label_dir;
  io::write_text_atomically((fs::path(options.output_root) / "corruptions.json").string(), m.dump(2) + "\n");

  const auto source = [&](int64_t i) {
    SourceScan in;
    in.id = dataset.id(static_cast<size_t>(i));
    const std::string seq = in.id.substr(0, in.id.find('/'));
    const std::string stem = in.id.substr(in.id.find('/') + 1);
    in.points_file = fs::path("sequences") / seq / "velodyne" / (stem + ".bin");
    in.labels_file = fs::path("sequences") / seq / "labels" / (stem + ".label");
    const std::string label_path =
        (fs::path(options.input_root) / "sequences" / seq / options.label_dir / (stem + ".label")).string();
    in.load = [&dataset, i, label_path](data::Scan& scan, at::Tensor& raw) {
      scan = dataset.get(static_cast<size_t>(i));
      raw = data::read_semantic_kitti_labels(label_path, scan.num_points());
    };
    return in;
  };
  // .bin: N x 4 float32; .label: uint32 per point (the raw id in the low 16 bits, as SemanticKITTI-C).
  const auto write = [](const data::Scan& scan, const std::vector<int64_t>& raw_ids, const std::string& points_path,
                        const std::string& labels_path) {
    const at::Tensor points = scan.points.contiguous();
    std::vector<uint32_t> out_labels(raw_ids.begin(), raw_ids.end());
    io::write_file_atomically(points_path, [&](std::ostream& os) {
      os.write(reinterpret_cast<const char*>(points.data_ptr<float>()),
               static_cast<std::streamsize>(scan.num_points() * 4 * sizeof(float)));
    });
    io::write_file_atomically(labels_path, [&](std::ostream& os) {
      os.write(reinterpret_cast<const char*>(out_labels.data()),
               static_cast<std::streamsize>(out_labels.size() * sizeof(uint32_t)));
    });
  };
  return run_corrupt_loop(options, settings, context, total, ignore_raw, source, write);
}

}  // namespace limoe::corrupt

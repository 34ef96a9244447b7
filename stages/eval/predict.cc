// Inference over scan files or a dataset: forward, argmax, .label / PLY / BEV outputs.
#include "stages/eval/predict.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <stdexcept>
#include <unordered_map>

#include "limoe/data/image_io.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/multi_sweep_scan.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/io/atomic_file.h"
#include "limoe/data/scan_file.h"
#include "limoe/io/prediction_files.h"
#include "limoe/viz/palette.h"
#include "stages/eval/tta.h"

namespace limoe::stages {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

bool is_scan_file(const fs::path& p) { return data::is_scan_file_name(p.string()); }

// "x.pcd.bin" -> "x", "000001.bin" -> "000001", "x.npy" -> "x".
std::string scan_stem(const fs::path& p) { return data::scan_file_stem(p.string()); }

bool is_dataset_root(const fs::path& p) {
  if (!fs::is_directory(p)) return false;
  if (fs::is_directory(p / "sequences")) return true;
  for (const auto& e : fs::directory_iterator(p))
    if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) return true;
  return false;
}

// One scan to predict: how to read it and where its outputs go (relative to the output root).
struct Item {
  std::string id;
  std::string out_stem;
  std::function<data::Scan()> read;
  std::string lidar_path;  // nuScenes submission: the keyframe file whose points the .bin must count
  size_t row = 0;          // dataset roots: the dataset row (multi-sweep input)
};

// The nuScenes table folder of a root: `version`, else the only v1.0-* / v1.01-* folder.
std::string submission_table_folder(const fs::path& root, const std::string& version) {
  if (!version.empty()) return version;
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(root))
    if (e.is_directory() && e.path().filename().string().rfind("v1.0", 0) == 0) found.push_back(e.path().filename().string());
  if (found.size() != 1)
    throw std::runtime_error(root.string() + ": " + std::to_string(found.size()) +
                             " nuScenes table folders (v1.0-*); pass --version to choose one");
  return found.front();
}

}  // namespace

InferSummary run_inference(const LoadedSegmentor& model, const InferOptions& o,
                           const std::function<void(const EvalProgress&)>& progress) {
  const auto t0 = Clock::now();
  if (o.input.empty()) throw std::invalid_argument("infer: --input is empty");
  if (o.output.empty()) throw std::invalid_argument("infer: --out is empty");
  const fs::path input(o.input);
  if (!fs::exists(input)) throw std::runtime_error(o.input + ": input scan file or folder not found");
  tta_views(o.tta);
  check_submission_format(o.submission.format);
  const std::string& submission = o.submission.format;
  if (submission == "nuscenes" && (o.ply || o.bev))
    throw std::invalid_argument("--submission nuscenes writes the lidarseg files only; drop --ply / --bev (or run infer "
                                "again without --submission for them)");
  if (!submission.empty() && !is_dataset_root(input))
    throw std::runtime_error(o.input + ": --submission " + submission + " needs a dataset root (" +
                             (submission == "nuscenes" ? "v1.0-*/ tables: the lidar sample_data tokens name the files"
                                                       : "sequences/: the sequence and frame numbers name the files") +
                             "), not a scan file or a folder of scans");

  std::shared_ptr<const data::LabelMap> labels = model.label_map;
  if (!o.label_map.empty()) labels = std::make_shared<const data::LabelMap>(data::LabelMap::load(o.label_map));
  if (!labels)
    throw std::runtime_error(model.path + ": the checkpoint's label map is unknown (its training data moved); pass "
                             "--label-map to write raw ids");
  if (labels->num_classes() != model.num_classes)
    throw std::runtime_error("label map '" + labels->name + "' (" + labels->path + ") has " +
                             std::to_string(labels->num_classes()) + " classes but the checkpoint " + model.path +
                             " predicts " + std::to_string(model.num_classes));
  const std::vector<int64_t> inverse = io::inverse_label_map(*labels);
  const std::vector<int64_t> nuscenes_ids =
      submission == "nuscenes" ? nuscenes_submission_ids(labels->class_names, o.submission.class_map, model.path)
                               : std::vector<int64_t>{};
  const std::vector<viz::Rgb> palette = viz::class_palette(*labels);
  const int64_t C = model.num_classes;

  std::vector<Item> items;
  std::shared_ptr<data::Dataset> dataset;
  if (is_dataset_root(input)) {
    data::DatasetSpec spec;
    spec.root = o.input;
    spec.label_map = o.label_map.empty() ? labels->path : o.label_map;
    if (spec.label_map.empty()) spec.label_map = labels->name;
    spec.label_dir = o.label_dir;
    spec.sequences = o.sequences;
    spec.version = o.version;
    spec.cameras = {"none"};
    spec.load_images = false;
    try {
      dataset = data::open_dataset(spec);
    } catch (const std::exception&) {
      // No ground truth (e.g. the test split): predict without error maps.
      spec.load_labels = false;
      dataset = data::open_dataset(spec);
    }
    if (dataset->label_map().num_classes() != C)
      throw std::runtime_error(o.input + ": the dataset's label map has " + std::to_string(dataset->label_map().num_classes()) +
                               " classes, the checkpoint " + model.path + " predicts " + std::to_string(C));
    const bool kitti = dataset->layout() == "kitti";
    if (!submission.empty() && dataset->layout() != (submission == "nuscenes" ? "nuscenes" : "kitti"))
      throw std::runtime_error(o.input + ": --submission " + submission + " needs a " +
                               (submission == "nuscenes" ? "nuScenes" : "SemanticKITTI") + "-layout dataset; this one is " +
                               dataset->layout());
    // nuScenes submissions name files by the LiDAR sample_data token, which only the tables know.
    std::unordered_map<std::string, data::NuScenesFrame> frames;
    if (submission == "nuscenes") {
      data::NuScenesOptions no;
      no.root = o.input;
      no.version = submission_table_folder(input, o.version);
      no.label_map = spec.label_map;
      no.cameras = {};
      no.load_images = false;
      no.load_labels = false;
      const data::NuScenesDataset tables(no);
      for (size_t i = 0; i < tables.size(); ++i) frames.emplace(tables.id(i), tables.frame(i));
    }
    for (size_t i = 0; i < dataset->size(); ++i) {
      const std::string id = dataset->id(i);
      std::string stem, lidar_path;
      if (submission == "nuscenes") {
        const auto f = frames.find(id);
        if (f == frames.end()) throw std::runtime_error(o.input + ": sample " + id + " has no LIDAR_TOP keyframe record");
        stem = (fs::path("lidarseg") / o.submission.split / (f->second.lidar_token + "_lidarseg")).string();
        lidar_path = f->second.lidar_path;
      } else if (kitti) {
        const size_t slash = id.find('/');
        stem = (fs::path("sequences") / id.substr(0, slash) / "predictions" / id.substr(slash + 1)).string();
      }
      items.push_back({id, stem, [dataset, i] { return dataset->get(i); }, lidar_path, i});
    }
  } else {
    std::vector<fs::path> files;
    if (fs::is_directory(input)) {
      for (const auto& e : fs::directory_iterator(input))
        if (e.is_regular_file() && is_scan_file(e.path())) files.push_back(e.path());
      std::sort(files.begin(), files.end());
      if (files.empty()) throw std::runtime_error(o.input + ": no *.bin / *.pcd.bin / *.pcd / *.ply / *.npy scan files in this folder");
    } else {
      if (!is_scan_file(input)) throw std::runtime_error(o.input + ": not a scan file (*.bin, *.pcd.bin, *.pcd, *.ply or *.npy)");
      files.push_back(input);
    }
    for (const auto& f : files) {
      // Only KITTI .bin files have .label files beside them (or in ../labels).
      const bool nuscenes = data::scan_file_format(f.string()) != "kitti .bin";
      items.push_back({scan_stem(f), scan_stem(f), [f, nuscenes, labels] {
                         data::Scan s = data::read_scan_file(f.string());
                         s.id = scan_stem(f);
                         for (const fs::path& l : {f.parent_path() / (scan_stem(f) + ".label"),
                                                   f.parent_path().parent_path() / "labels" / (scan_stem(f) + ".label")})
                           if (!nuscenes && fs::exists(l)) {
                             s.labels = labels->map(data::read_semantic_kitti_labels(l.string(), s.num_points()), l.string());
                             break;
                           }
                         return s;
                       },
                       std::string(), 0});
    }
  }
  if (o.max_scans > 0 && static_cast<int64_t>(items.size()) > o.max_scans) items.resize(static_cast<size_t>(o.max_scans));
  const int64_t sweeps = o.sweeps >= 0 ? o.sweeps : trained_sweeps(model);
  if (sweeps > 0 && !dataset)
    throw std::runtime_error(o.input + ": the checkpoint " + model.path + " takes " + std::to_string(sweeps) +
                             " earlier sweeps per scan (data.train.sweeps), which only a dataset root's tables or poses "
                             "give; pass a dataset root");

  InferSummary sum;
  const fs::path out(o.output);
  fs::create_directories(out);
  if (submission == "nuscenes") {
    if (o.submission.split.empty() || o.submission.split.find('/') != std::string::npos)
      throw std::invalid_argument("--submission-split '" + o.submission.split + "': expected a folder name such as test");
    fs::create_directories(out / "lidarseg" / o.submission.split);
  }
  for (size_t k = 0; k < items.size(); ++k) {
    Item& it = items[k];
    // Multi-sweep input: the key frame's rows come first; only they are predicted and written.
    int64_t key_points = -1;
    data::Scan scan;
    if (sweeps > 0) {
      data::SweepScan ss = data::with_earlier_sweeps(*dataset, it.row, sweeps, C);
      key_points = ss.key_points;
      scan = std::move(ss.scan);
    } else {
      scan = it.read();
    }
    scan.cameras.clear();
    data::validate_scan(scan, C);
    if (it.out_stem.empty()) it.out_stem = scan_stem(fs::path(scan.source));
    // An empty scan has an empty prediction (an empty .label file, one row per point); the
    // nets need at least one point, so it does not go through the model.
    const auto tf = Clock::now();
    at::Tensor logits = scan.num_points() == 0
                            ? at::zeros({0, C}, at::kFloat)
                            : tta_logits(model, scan, o.tta);
    if (key_points >= 0 && logits.dim() == 2 && logits.size(0) == scan.num_points()) {
      logits = logits.narrow(0, 0, key_points);
      scan.points = scan.points.narrow(0, 0, key_points).narrow(1, 0, 4).contiguous();
      if (scan.labels.defined()) scan.labels = scan.labels.narrow(0, 0, key_points);
    }
    sum.forward_seconds += std::chrono::duration<double>(Clock::now() - tf).count();
    if (logits.dim() != 2 || logits.size(0) != scan.num_points())
      throw std::runtime_error(scan.source + ": the model gave " + std::to_string(logits.size(0)) + " rows for " +
                               std::to_string(scan.num_points()) + " points");
    const at::Tensor pred = logits.argmax(1);
    InferredScan r;
    r.id = it.id;
    r.points = scan.num_points();
    r.has_labels = scan.has_labels();
    const std::string base = (out / it.out_stem).string();
    if (submission == "nuscenes") {
      // The devkit compares the prediction count with the keyframe's lidarseg file: one per point.
      const auto bytes = fs::file_size(it.lidar_path);
      if (bytes != static_cast<uintmax_t>(scan.num_points()) * 20)
        throw std::runtime_error(it.lidar_path + ": " + std::to_string(bytes) + " bytes but " +
                                 std::to_string(scan.num_points()) + " points were read (expected 20 bytes per point)");
      r.label_file = base + ".bin";
      io::write_nuscenes_lidarseg_file(r.label_file, pred, nuscenes_ids);
      sum.points += r.points;
      sum.scans.push_back(r);
      if (progress) progress(EvalProgress{static_cast<int64_t>(k + 1), static_cast<int64_t>(items.size()), it.id});
      continue;
    }
    r.label_file = base + ".label";
    io::write_kitti_label_file(r.label_file, pred, inverse);
    const at::Tensor colours = (o.ply || o.bev) ? viz::colourize(pred, palette) : at::Tensor();
    if (o.ply) {
      r.ply_file = base + ".ply";
      io::write_ply(r.ply_file, scan.points, colours);
    }
    if (o.bev) {
      r.bev_file = base + "_pred.png";
      data::write_image_png(r.bev_file, viz::render_bev(scan.points, colours, o.bev_options));
      if (scan.has_labels()) {
        r.error_file = base + "_error.png";
        data::write_image_png(r.error_file, viz::render_bev(scan.points, viz::error_colours(pred, scan.labels, C), o.bev_options));
      }
    }
    sum.points += r.points;
    sum.scans.push_back(r);
    if (progress) progress(EvalProgress{static_cast<int64_t>(k + 1), static_cast<int64_t>(items.size()), it.id});
  }
  if (submission == "nuscenes") {
    fs::create_directories(out / o.submission.split);
    io::write_text_atomically((out / o.submission.split / "submission.json").string(),
                              nuscenes_submission_meta(o.submission).dump(2) + "\n");
  }
  sum.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return sum;
}

}  // namespace limoe::stages

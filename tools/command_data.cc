// `limoe_train generate` (synthetic dataset into a folder) and `inspect` (dataset or one scan).
#include <ATen/ATen.h>

#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <set>
#include <nlohmann/json.hpp>

#include "limoe/data/dataset.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/scan_file.h"
#include "limoe/data/synthetic/world.h"
#include "limoe/geometry/camera_projection.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/progress.h"
#include "tools/commands.h"
#include "tools/data_commands.h"

namespace limoe::tools {
namespace {

// Per-dataset (or per-scan) summary gathered for printing.
struct Summary {
  std::string path, layout, label_map;
  int64_t scans = 0, points = 0, labeled_points = 0;
  std::vector<std::string> class_names;
  std::vector<int64_t> class_counts;  // num_classes + 1 (last = ignore)
  std::map<std::string, int64_t> camera_points;  // points landing in each camera
  std::map<std::string, std::string> camera_sizes;
  bool has_ring = false;
};

void add_scan(Summary& s, const data::Scan& scan, int64_t num_classes) {
  s.scans += 1;
  s.points += scan.num_points();
  s.has_ring = s.has_ring || scan.has_ring();
  if (scan.has_labels() && num_classes > 0) {
    at::Tensor counts = at::bincount(scan.labels.clamp(0, num_classes), {}, num_classes + 1);
    for (int64_t c = 0; c <= num_classes; ++c) s.class_counts[c] += counts[c].item<int64_t>();
    s.labeled_points += scan.num_points();
  }
  for (const auto& cam : scan.cameras) {
    auto pairs = geometry::project_to_camera(scan.points, cam);
    s.camera_points[cam.name] += pairs.size();
    s.camera_sizes[cam.name] = std::to_string(cam.width) + "x" + std::to_string(cam.height);
  }
}

nlohmann::json to_json(const Summary& s) {
  nlohmann::json j;
  j["path"] = s.path;
  j["layout"] = s.layout;
  j["label_map"] = s.label_map;
  j["scans"] = s.scans;
  j["points"] = s.points;
  j["has_ring"] = s.has_ring;
  nlohmann::json hist = nlohmann::json::object();
  for (size_t c = 0; c < s.class_names.size(); ++c) hist[s.class_names[c]] = s.class_counts[c];
  if (!s.class_counts.empty()) hist["ignore"] = s.class_counts.back();
  j["labeled_points"] = s.labeled_points;
  j["class_histogram"] = hist;
  nlohmann::json cams = nlohmann::json::object();
  for (const auto& [name, n] : s.camera_points) cams[name] = {{"points", n}, {"size", s.camera_sizes.at(name)}};
  j["cameras"] = cams;
  return j;
}

void print_pretty(const Summary& s) {
  std::cout << "path:      " << s.path << "\nlayout:    " << s.layout << "\nscans:     " << s.scans
            << "\npoints:    " << s.points << (s.scans ? " (" + std::to_string(s.points / s.scans) + " per scan)" : "")
            << "\nring ids:  " << (s.has_ring ? "yes" : "no") << "\n";
  if (s.labeled_points > 0) {
    std::cout << "labels (" << s.label_map << "):\n";
    for (size_t c = 0; c < s.class_counts.size(); ++c) {
      const std::string name = c < s.class_names.size() ? s.class_names[c] : "ignore";
      const double pct = 100.0 * static_cast<double>(s.class_counts[c]) / static_cast<double>(s.labeled_points);
      std::cout << "  " << std::left << std::setw(22) << name << std::right << std::setw(10) << s.class_counts[c]
                << std::fixed << std::setprecision(2) << std::setw(8) << pct << " %\n";
    }
  } else {
    std::cout << "labels:    none\n";
  }
  if (s.camera_points.empty()) std::cout << "cameras:   none\n";
  for (const auto& [name, n] : s.camera_points)
    std::cout << "camera " << std::left << std::setw(16) << name << std::right << s.camera_sizes.at(name)
              << "  points inside (depth > 1 m): " << n << "\n";
}

constexpr const char* kGenerator = "limoe_train generate";

// Top-level entries of a folder (empty when it does not exist).
std::set<std::string> entries_of(const std::filesystem::path& dir) {
  std::set<std::string> out;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return out;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) out.insert(e.path().filename().string());
  return out;
}

// generate --out: a new or empty folder, or an earlier generate output (its dataset.json says so),
// which is replaced whole so that old and new scans never mix; anything else only with --force.
void prepare_generate_folder(const GenerateArgs& a) {
  namespace fs = std::filesystem;
  const fs::path root(a.out);
  std::error_code ec;
  if (fs::exists(root, ec) && !fs::is_directory(root, ec))
    throw std::invalid_argument("--out " + a.out + ": is a file; give a folder");
  if (!fs::is_directory(root, ec) || fs::is_empty(root, ec)) return;
  nlohmann::json m;
  bool ours = false;
  try {
    m = nlohmann::json::parse(io::read_file((root / data::kDatasetManifest).string()));
    ours = m.is_object() && m.value("generator", std::string()) == kGenerator;
  } catch (const std::exception&) {
    ours = false;
  }
  if (!ours) {
    if (a.force) return;
    throw std::invalid_argument("--out " + a.out + ": the folder is not empty and is not an earlier `" + kGenerator +
                                "` output (no " + data::kDatasetManifest + " written by it); choose an empty or new "
                                "folder, or add --force to write into it anyway (old and new files would mix)");
  }
  std::vector<std::string> names;
  if (m.contains("contents") && m["contents"].is_array()) {
    for (const auto& n : m["contents"])
      if (n.is_string()) names.push_back(n.get<std::string>());
  } else {
    names = {"sequences", "v1.0-mini", "lidarseg", "samples", "sweeps"};  // written before "contents" was recorded
  }
  names.push_back(data::kDatasetManifest);
  int64_t removed = 0;
  for (const auto& n : names) {
    if (n.empty() || n == "." || n == ".." || n.find('/') != std::string::npos) continue;
    removed += static_cast<int64_t>(fs::remove_all(root / n, ec));
  }
  std::cerr << "generate: replacing the earlier generate output in " << a.out << " (" << removed << " files removed)\n";
}

}  // namespace

void run_generate(const GenerateArgs& a) {
  if (a.sweeps > 0 && a.layout != "nuscenes")
    throw std::invalid_argument("generate: --sweeps needs --layout nuscenes (the kitti layout's scans are its sweeps)");
  prepare_generate_folder(a);
  const std::set<std::string> before = entries_of(a.out);
  data::SyntheticOptions o = data::SyntheticOptions::from_preset(a.preset);
  o.seed = a.seed;
  o.num_cameras = a.cameras;
  o.image_width = a.image_width;
  o.image_height = a.image_height;
  if (a.azimuth_steps > 0) o.azimuth_steps = a.azimuth_steps;
  o.sweeps_per_scan = a.sweeps;
  o.scans_per_scene = a.scans_per_scene;
  io::Progress progress("generate " + a.preset, a.scans);
  auto report = [&](int64_t done, int64_t) { progress.update(done); };
  if (a.layout == "kitti") {
    data::write_kitti_layout(o, a.out, a.scans, a.sequence, report);
  } else if (a.layout == "nuscenes") {
    data::write_nuscenes_layout(o, a.out, a.scans, report);
  } else {
    throw std::invalid_argument("generate: --layout must be kitti or nuscenes, got '" + a.layout + "'");
  }
  progress.finish();
  nlohmann::json manifest = {{"generator", "limoe_train generate"}, {"label_map", "synthetic"}, {"preset", a.preset},
                             {"layout", a.layout}, {"scans", a.scans}, {"seed", a.seed}, {"cameras", a.cameras},
                             {"image_width", a.image_width}, {"image_height", a.image_height},
                             {"sweeps", a.sweeps}, {"scans_per_scene", a.scans_per_scene}};
  nlohmann::json contents = nlohmann::json::array();
  for (const auto& n : entries_of(a.out))
    if (!before.count(n) && n != data::kDatasetManifest) contents.push_back(n);
  manifest["contents"] = contents;
  if (a.layout == "nuscenes") {
    // Name the camera channels written, so readers open exactly those by default.
    nlohmann::json sensors = nlohmann::json::parse(io::read_file((std::filesystem::path(a.out) / "v1.0-mini" / "sensor.json").string()));
    nlohmann::json names = nlohmann::json::array();
    for (const auto& rec : sensors)
      if (rec.value("modality", "") == "camera") names.push_back(rec.value("channel", ""));
    manifest["camera_channels"] = names;
  }
  io::write_text_atomically((std::filesystem::path(a.out) / data::kDatasetManifest).string(), manifest.dump(2) + "\n");
  std::cout << "wrote " << a.scans << " " << a.preset << " scans (" << a.layout << " layout, seed " << a.seed
            << ", " << a.cameras << " camera(s)) to " << a.out << "\n";
}

void run_inspect(const InspectArgs& a) {
  Summary s;
  s.path = a.path;
  if (std::filesystem::is_regular_file(a.path)) {
    // A single scan file: points only (no labels or calibration without the dataset around it).
    s.layout = data::scan_file_format(a.path);
    data::Scan scan = data::read_scan_file(a.path);
    s.layout = s.layout == "kitti .bin" ? "kitti scan file" : s.layout == "nuscenes .pcd.bin" ? "nuscenes scan file"
                                                                                           : s.layout + " scan file";
    add_scan(s, scan, 0);
  } else {
    data::DatasetSpec spec;
    spec.root = a.path;
    spec.layout = a.layout;
    spec.label_map = a.label_map;
    spec.label_dir = a.label_dir;
    spec.sequences = a.sequences;
    spec.version = a.version;
    spec.load_images = !a.no_images;
    spec.cameras = a.cameras;
    auto ds = data::open_dataset(spec);
    s.layout = ds->layout();
    s.label_map = ds->label_map().name;
    s.class_names = ds->label_map().class_names;
    const int64_t C = ds->label_map().num_classes();
    s.class_counts.assign(static_cast<size_t>(C + 1), 0);
    const size_t n = a.limit > 0 ? std::min<size_t>(ds->size(), static_cast<size_t>(a.limit)) : ds->size();
    io::Progress progress("inspect", static_cast<int64_t>(n), a.json ? nullptr : nullptr);
    for (size_t i = 0; i < n; ++i) {
      add_scan(s, ds->get(i), C);
      progress.update(static_cast<int64_t>(i + 1));
    }
    progress.finish();
  }
  if (a.json)
    std::cout << to_json(s).dump(2) << "\n";
  else
    print_pretty(s);
}


void register_data_commands(CLI::App& app, GlobalOptions& global) {
  auto gen = std::make_shared<GenerateArgs>();
  CLI::App* g = app.add_subcommand("generate", "Generate a synthetic street-scene dataset into a folder");
  g->add_option("--out,-o", gen->out, "Output folder (new, empty, or an earlier generate output, which is replaced)")
      ->required();
  g->add_flag("--force", gen->force, "Write into a non-empty folder that is not an earlier generate output");
  g->add_option("--preset", gen->preset, "nuscenes-like (32 beams) or kitti-like (64 beams)")->capture_default_str();
  g->add_option("--layout", gen->layout, "On-disk layout: kitti or nuscenes")->capture_default_str();
  g->add_option("--scans,-n", gen->scans, "Number of scans")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  g->add_option("--seed", gen->seed, "Random seed (same seed, same dataset)")->capture_default_str();
  g->add_option("--cameras", gen->cameras, "Cameras around the car (1 = front only, up to 6)")
      ->capture_default_str()->check(CLI::Range(0, 6));
  g->add_option("--image-width", gen->image_width, "Camera image width")->capture_default_str()->check(CLI::Range(16, 8192));
  g->add_option("--image-height", gen->image_height, "Camera image height")->capture_default_str()->check(CLI::Range(16, 8192));
  g->add_option("--azimuth-steps", gen->azimuth_steps, "LiDAR firings per turn (0 = the preset's: 1084 / 2048)")
      ->capture_default_str()->check(CLI::Range(0, 100000));
  g->add_option("--sweeps", gen->sweeps, "LiDAR-only sweeps before each key frame (nuscenes layout, 20 Hz)")
      ->capture_default_str()->check(CLI::Range(0, 9));
  g->add_option("--scans-per-scene", gen->scans_per_scene, "Consecutive scans of one street (a scene / drive)")
      ->capture_default_str()->check(CLI::Range(1, 100000));
  g->add_option("--sequence", gen->sequence, "Sequence folder name (kitti layout)")->capture_default_str();
  g->callback([gen, &global] { global.action = [gen] { run_generate(*gen); }; });

  auto ins = std::make_shared<InspectArgs>();
  CLI::App* i = app.add_subcommand("inspect", "Summarise a dataset folder or a single scan file");
  i->add_option("path", ins->path, "Dataset root (sequences/ or v1.0-*/ inside) or a scan file (.bin, .pcd.bin, .pcd, .ply, .npy)")->required();
  i->add_option("--layout", ins->layout, "auto, kitti or nuscenes")->capture_default_str();
  i->add_option("--label-map", ins->label_map, "Label map name (configs/label_maps) or JSON path");
  i->add_option("--label-dir", ins->label_dir, "KITTI label folder name (e.g. velodyne)")->capture_default_str();
  i->add_option("--sequences", ins->sequences, "KITTI sequences to read (default: all)");
  i->add_option("--version", ins->version, "nuScenes version folder (default: the only one)");
  i->add_option("--limit", ins->limit, "Read at most this many scans (0 = all)")->capture_default_str();
  i->add_flag("--json", ins->json, "Machine-readable JSON output");
  i->add_flag("--no-images", ins->no_images, "Do not decode camera images (calibration only)");
  i->add_option("--cameras", ins->cameras, "Cameras to read (default: the layout's; 'none' for no cameras)");
  i->callback([ins, &global] { global.action = [ins] { run_inspect(*ins); }; });
}

}  // namespace limoe::tools

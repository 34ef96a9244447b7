// SemanticKITTI layout reader.
#include "limoe/data/kitti_reader.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "limoe/data/camera_files.h"
#include "limoe/data/file_bytes.h"
#include "limoe/data/point_file.h"
#include "limoe/data/ring_recovery.h"

namespace limoe::data {
namespace {

namespace fs = std::filesystem;

std::string image_file(const fs::path& seq_dir, const std::string& camera, const std::string& stem) {
  const fs::path png = seq_dir / camera / (stem + ".png");
  std::error_code ec;
  if (fs::exists(png, ec)) return png.string();
  const fs::path jpg = seq_dir / camera / (stem + ".jpg");
  if (fs::exists(jpg, ec)) return jpg.string();
  return png.string();  // reported as missing by the reader
}

}  // namespace

Scan read_kitti_scan(const std::string& bin_path) {
  Scan s;
  s.points = read_float_records(bin_path, 4, "KITTI velodyne scan");
  s.source = bin_path;
  s.id = fs::path(bin_path).stem().string();
  return s;
}

Camera make_kitti_camera(const std::string& name, const std::string& image_path, const KittiCalib& calib,
                         bool load_image, const LabelMap& labels) {
  const int cam = kitti_camera_index(name);
  Camera c;
  c.name = name;
  c.image_path = image_path;
  c.intrinsics = calib.intrinsics(cam);
  c.lidar_to_cam = calib.lidar_to_cam(cam);
  if (load_image) load_camera_pixels(c, labels);
  else load_camera_size(c);
  return c;
}

KittiDataset::KittiDataset(KittiOptions options) : options_(std::move(options)) {
  label_map_ = LabelMap::load(options_.label_map);
  if (options_.root.empty()) throw std::runtime_error("KITTI dataset: root folder is empty");
  require_directory(options_.root, "KITTI dataset root");
  const fs::path seq_root = fs::path(options_.root) / "sequences";
  require_directory(seq_root.string(), "KITTI 'sequences'");
  for (const auto& cam : options_.cameras) kitti_camera_index(cam);  // reject bad names early

  std::vector<std::string> sequences = options_.sequences;
  if (sequences.empty()) {
    for (const auto& e : fs::directory_iterator(seq_root))
      if (e.is_directory()) sequences.push_back(e.path().filename().string());
    std::sort(sequences.begin(), sequences.end());
    if (sequences.empty()) throw std::runtime_error(seq_root.string() + ": no sequence folders");
  }
  for (const auto& seq : sequences) {
    const fs::path seq_dir = seq_root / seq;
    require_directory(seq_dir.string(), "KITTI sequence");
    const fs::path velo = seq_dir / options_.velodyne_dir;
    require_directory(velo.string(), "velodyne");
    if (options_.load_labels) require_directory((seq_dir / options_.label_dir).string(), "label");
    if (!options_.cameras.empty()) {
      calibs_.emplace_back(seq, read_kitti_calib((seq_dir / "calib.txt").string()));
      for (const auto& cam : options_.cameras) {
        calibs_.back().second.projection(kitti_camera_index(cam));  // P_cam must exist
        require_directory((seq_dir / cam).string(), "camera '" + cam + "'");
      }
    }
    std::vector<Item> found;
    for (const auto& e : fs::directory_iterator(velo)) {
      if (!e.is_regular_file() || e.path().extension() != ".bin") continue;
      found.push_back({seq, e.path().stem().string(), e.path().string()});
    }
    std::sort(found.begin(), found.end(), [](const Item& a, const Item& b) { return a.stem < b.stem; });
    for (auto& it : found) {
      if (options_.load_labels) {
        const fs::path label = seq_dir / options_.label_dir / (it.stem + ".label");
        require_file(label.string(), "label file for scan " + it.bin_path);
      }
      items_.push_back(std::move(it));
    }
  }
  if (items_.empty())
    throw std::runtime_error(seq_root.string() + ": no .bin scans found in '" + options_.velodyne_dir +
                             "' of the selected sequences");
}

const KittiDataset::Item& KittiDataset::item(size_t i) const {
  if (i >= items_.size())
    throw std::out_of_range("KITTI dataset " + options_.root + ": index " + std::to_string(i) +
                            " out of range (size " + std::to_string(items_.size()) + ")");
  return items_[i];
}

std::string KittiDataset::id(size_t i) const {
  const Item& it = item(i);
  return it.sequence + "/" + it.stem;
}

std::string KittiDataset::scan_path(size_t i) const { return item(i).bin_path; }

const KittiCalib& KittiDataset::calibration(const std::string& sequence) const {
  for (const auto& [seq, calib] : calibs_)
    if (seq == sequence) return calib;
  throw std::runtime_error("KITTI dataset " + options_.root + ": no calibration loaded for sequence '" +
                           sequence + "' (no cameras requested?)");
}

Scan KittiDataset::get(size_t i) const {
  const Item& it = item(i);
  Scan s = read_kitti_scan(it.bin_path);
  s.id = it.sequence + "/" + it.stem;
  const fs::path seq_dir = fs::path(options_.root) / "sequences" / it.sequence;
  if (options_.load_labels) {
    const std::string label = (seq_dir / options_.label_dir / (it.stem + ".label")).string();
    s.labels = label_map_.map(read_semantic_kitti_labels(label, s.num_points()), label);
  }
  if (options_.recover_rings) s.ring = recover_rings(s.points, options_.num_rings);
  for (const auto& cam : options_.cameras)
    s.cameras.push_back(make_kitti_camera(cam, image_file(seq_dir, cam, it.stem), calibration(it.sequence),
                                          options_.load_images, label_map_));
  validate_scan(s, label_map_.num_classes());
  return s;
}

}  // namespace limoe::data

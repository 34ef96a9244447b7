// SemanticKITTI layout reader.
#include "limoe/data/kitti_reader.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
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

// Lines of `n` numbers (poses.txt: 12, times.txt: 1); blank lines skipped; errors name file and line.
std::vector<std::vector<double>> read_number_lines(const std::string& path, size_t n, const std::string& what) {
  std::istringstream in(read_file_text(path, what));
  std::vector<std::vector<double>> rows;
  std::string line;
  for (size_t line_no = 1; std::getline(in, line); ++line_no) {
    std::istringstream ls(line);
    std::vector<double> v;
    std::string tok;
    while (ls >> tok) {
      size_t used = 0;
      double x = 0;
      try {
        x = std::stod(tok, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != tok.size() || !std::isfinite(x))
        throw std::runtime_error(path + ": line " + std::to_string(line_no) + ": '" + tok + "' is not a finite number");
      v.push_back(x);
    }
    if (v.empty()) continue;
    if (v.size() != n)
      throw std::runtime_error(path + ": line " + std::to_string(line_no) + ": expected " + std::to_string(n) +
                               " numbers, got " + std::to_string(v.size()));
    rows.push_back(std::move(v));
  }
  return rows;
}

constexpr double kMaxFrameGap = 1.0;  // s between consecutive scans (KITTI: 0.1)

size_t frame_number(const std::string& stem, const std::string& bin_path) {
  size_t used = 0;
  unsigned long v = 0;
  try {
    v = std::stoul(stem, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != stem.size() || stem.empty())
    throw std::runtime_error(bin_path + ": multi-scan input needs numbered scans (NNNNNN.bin) to find their pose");
  return static_cast<size_t>(v);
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
    // Poses (optional): what temporal input needs; checked against the scans up front.
    Motion motion;
    motion.poses_path = (seq_dir / "poses.txt").string();
    std::error_code ec;
    if (fs::exists(motion.poses_path, ec)) {
      const KittiCalib calib = read_kitti_calib((seq_dir / "calib.txt").string());
      const Mat4 tr = calib.velo_to_rect();
      const Mat4 tr_inv = rigid_inverse(tr);
      for (const auto& row : read_number_lines(motion.poses_path, 12, "KITTI poses")) {
        const Mat4 cam_pose{row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7],
                            row[8], row[9], row[10], row[11], 0, 0, 0, 1};
        motion.lidar_poses.push_back(mat4_mul(tr_inv, mat4_mul(cam_pose, tr)));
      }
      const std::string times = (seq_dir / "times.txt").string();
      if (fs::exists(times, ec))
        for (const auto& row : read_number_lines(times, 1, "KITTI times")) motion.times.push_back(row[0]);
      for (const auto& it : found) {
        const size_t frame = frame_number(it.stem, it.bin_path);
        if (frame >= motion.lidar_poses.size())
          throw std::runtime_error(motion.poses_path + ": has " + std::to_string(motion.lidar_poses.size()) +
                                   " poses, scan " + it.bin_path + " needs line " + std::to_string(frame + 1));
        if (!motion.times.empty() && frame >= motion.times.size())
          throw std::runtime_error((seq_dir / "times.txt").string() + ": has " + std::to_string(motion.times.size()) +
                                   " times, scan " + it.bin_path + " needs line " + std::to_string(frame + 1));
      }
    }
    motions_.emplace_back(seq, std::move(motion));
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

const KittiDataset::Motion& KittiDataset::motion(const std::string& sequence) const {
  for (const auto& [seq, m] : motions_)
    if (seq == sequence) return m;
  throw std::logic_error("KITTI dataset: no motion record for sequence '" + sequence + "'");
}

double KittiDataset::frame_time(const Motion& m, size_t frame) const {
  return m.times.empty() ? 0.1 * static_cast<double>(frame) : m.times[frame];  // KITTI's 10 Hz
}

std::optional<size_t> KittiDataset::neighbour(size_t i, int64_t step) const {
  const Item& it = item(i);
  const int64_t at = static_cast<int64_t>(i) + step;
  if (at < 0 || at >= static_cast<int64_t>(items_.size())) return std::nullopt;
  const Item& other = items_[static_cast<size_t>(at)];
  if (other.sequence != it.sequence) return std::nullopt;
  // times.txt marks a cut in the recording (e.g. the synthetic world's scene changes) as a jump:
  // scans more than kMaxFrameGap apart per step are not consecutive.
  const Motion& m = motion(it.sequence);
  if (!m.times.empty()) {
    const size_t a = std::min(i, static_cast<size_t>(at)), b = std::max(i, static_cast<size_t>(at));
    for (size_t k = a; k < b; ++k) {
      const double gap = frame_time(m, frame_number(items_[k + 1].stem, items_[k + 1].bin_path)) -
                         frame_time(m, frame_number(items_[k].stem, items_[k].bin_path));
      if (gap > kMaxFrameGap) return std::nullopt;
    }
  }
  return static_cast<size_t>(at);
}

std::optional<Mat4> KittiDataset::lidar_pose(size_t i) const {
  const Item& it = item(i);
  const Motion& m = motion(it.sequence);
  if (m.lidar_poses.empty()) return std::nullopt;
  return m.lidar_poses[frame_number(it.stem, it.bin_path)];
}

MultiSweep KittiDataset::sweeps(size_t i, int64_t count) const {
  if (count < 0) throw std::invalid_argument("KITTI sweeps: count must be >= 0, got " + std::to_string(count));
  const Item& key = item(i);
  const Scan key_scan = read_kitti_scan(key.bin_path);
  std::vector<SweepPart> parts;
  if (count > 0) {
    const Motion& m = motion(key.sequence);
    if (m.lidar_poses.empty())
      throw std::runtime_error(m.poses_path + ": not found; multi-scan input (sweeps > 0) needs the sequence's poses");
    const size_t key_frame = frame_number(key.stem, key.bin_path);
    const Mat4 world_to_key = rigid_inverse(m.lidar_poses[key_frame]);
    for (int64_t k = 1; k <= count; ++k) {
      const std::optional<size_t> j = neighbour(i, -k);
      if (!j) break;  // the sequence starts here
      const Item& earlier = items_[*j];
      const size_t frame = frame_number(earlier.stem, earlier.bin_path);
      SweepPart part;
      part.source = earlier.bin_path;
      part.points = read_kitti_scan(earlier.bin_path).points;
      part.sweep_to_key = mat4_mul(world_to_key, m.lidar_poses[frame]);
      part.time_lag = frame_time(m, key_frame) - frame_time(m, frame);
      parts.push_back(std::move(part));
    }
  }
  return merge_sweeps(key_scan.points, key.bin_path, parts);
}

Scan KittiDataset::get(size_t i) const {
  const Item& it = item(i);
  Scan s = read_kitti_scan(it.bin_path);
  s.id = it.sequence + "/" + it.stem;
  s.ego_pose = lidar_pose(i);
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

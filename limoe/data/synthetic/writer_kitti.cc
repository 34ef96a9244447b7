// write_kitti_layout(): a SemanticKITTI-style sequence of synthetic scans (docs/formats.md §1).
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "limoe/data/synthetic/files.h"
#include "limoe/data/synthetic/geometry.h"
#include "limoe/data/synthetic/world.h"
#include "limoe/io/atomic_file.h"

namespace limoe::data {
namespace {

namespace syn = synthetic;

void append_row(std::ostringstream& os, const char* key, const std::array<double, 12>& v) {
  os << key << ":";
  char buf[32];
  for (double x : v) {
    std::snprintf(buf, sizeof(buf), " %.12e", x);
    os << buf;
  }
  os << "\n";
}

// Odometry calib.txt: P0..P3 in the rectified cam0 frame (cam0 = the colour camera image_2 here,
// so P2 = K [I | 0]); Tr maps LiDAR points into that frame.
std::string calib_text(const SyntheticWorld& world) {
  const std::array<double, 9> k = world.camera_intrinsics(0);
  const syn::Rigid tr = syn::Rigid::from_matrix(world.camera_to_ego(0)).inverse() *
                        syn::Rigid::from_matrix(world.lidar_to_ego());
  auto projection = [&](double baseline) {
    return std::array<double, 12>{k[0], k[1], k[2], -k[0] * baseline, k[3], k[4], k[5], 0, k[6], k[7], k[8], 0};
  };
  const std::array<double, 16> t = tr.matrix();
  std::ostringstream os;
  append_row(os, "P0", projection(0));
  append_row(os, "P1", projection(0.54));  // a grey stereo partner 0.54 m to the right (not rendered)
  append_row(os, "P2", projection(0));
  append_row(os, "P3", projection(0.54));
  append_row(os, "Tr", {t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9], t[10], t[11]});
  return os.str();
}

}  // namespace

void write_kitti_layout(const SyntheticOptions& options, const std::string& root, int64_t num_scans,
                        const std::string& sequence, std::function<void(int64_t, int64_t)> progress) {
  namespace fs = std::filesystem;
  if (num_scans < 0) throw std::invalid_argument("write_kitti_layout: num_scans must be >= 0, got " + std::to_string(num_scans));
  if (root.empty()) throw std::invalid_argument("write_kitti_layout: root folder is empty");
  if (sequence.empty() || sequence.find('/') != std::string::npos || sequence == "." || sequence == "..")
    throw std::invalid_argument("write_kitti_layout: bad sequence name '" + sequence + "'");
  SyntheticOptions o = options;
  o.convention = "kitti";
  if (o.num_cameras > 1)
    throw std::invalid_argument("write_kitti_layout: the KITTI layout holds one camera (image_2), got num_cameras = " +
                                std::to_string(o.num_cameras) + " (use write_nuscenes_layout for more)");
  const SyntheticWorld world(o);
  const fs::path seq = fs::path(root) / "sequences" / sequence;
  for (const char* sub : {"velodyne", "labels"}) fs::create_directories(seq / sub);
  if (o.num_cameras > 0) fs::create_directories(seq / "image_2");
  io::write_text_atomically((seq / "calib.txt").string(), calib_text(world));

  std::vector<uint32_t> labels;
  // poses.txt (cam0 of scan i -> cam0 of scan 0, 3x4 a line) and times.txt (seconds since scan 0),
  // as the odometry benchmark ships them; a scene cut shows as a jump in both.
  std::ostringstream poses, times;
  syn::Rigid cam0_first;
  int64_t t0 = 0;
  const syn::Rigid cam0_mount = syn::Rigid::from_matrix(world.camera_to_ego(0));
  for (int64_t i = 0; i < num_scans; ++i) {
    const SyntheticFrame f = world.generate_frame(i);
    const syn::Rigid cam0 = syn::Rigid::from_matrix(f.ego_to_global) * cam0_mount;
    if (i == 0) {
      cam0_first = cam0;
      t0 = f.timestamp_us;
    }
    const std::array<double, 16> rel = (cam0_first.inverse() * cam0).matrix();
    char buf[32];
    for (int k = 0; k < 12; ++k) {
      std::snprintf(buf, sizeof(buf), "%s%.12e", k ? " " : "", rel[k]);
      poses << buf;
    }
    poses << "\n";
    std::snprintf(buf, sizeof(buf), "%.6e\n", static_cast<double>(f.timestamp_us - t0) * 1e-6);
    times << buf;
    const std::string stem = syn::six_digits(i);
    syn::write_binary_atomically((seq / "velodyne" / (stem + ".bin")).string(), f.points.data(),
                                 f.points.size() * sizeof(float));
    labels.resize(f.raw_labels.size());
    for (size_t p = 0; p < labels.size(); ++p)
      labels[p] = static_cast<uint32_t>(f.raw_labels[p]) | (static_cast<uint32_t>(f.instances[p]) << 16);
    syn::write_binary_atomically((seq / "labels" / (stem + ".label")).string(), labels.data(),
                                 labels.size() * sizeof(uint32_t));
    for (const SyntheticCameraFrame& c : f.cameras) {
      const auto png = syn::encode_png_rgb(c.rgb, c.width, c.height);
      syn::write_binary_atomically((seq / "image_2" / (stem + ".png")).string(), png.data(), png.size());
      const auto mask = syn::encode_png_gray(c.mask, c.width, c.height);
      syn::write_binary_atomically((seq / "image_2" / (stem + ".mask.png")).string(), mask.data(), mask.size());
    }
    if (progress) progress(i + 1, num_scans);
  }
  io::write_text_atomically((seq / "poses.txt").string(), poses.str());
  io::write_text_atomically((seq / "times.txt").string(), times.str());
}

}  // namespace limoe::data

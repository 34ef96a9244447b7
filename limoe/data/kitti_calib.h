// KITTI calibration files (odometry calib.txt and object calib) and the LiDAR -> camera chain.
// Not for: reading scans or images (kitti_reader.h) or the mmdet3d JSON calibration copies.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

namespace limoe::data {

// Raw entries of a calibration file, keyed as written ("P2", "Tr", "R0_rect", ...).
struct KittiCalib {
  std::map<std::string, std::vector<double>> entries;
  std::string source;  // file it came from, for error messages

  // Rigid LiDAR -> camera `cam` (0..3) transform, 4x4 row-major. For odometry it is Tr, for
  // object calib R0_rect · Tr_velo_to_cam; the P_cam 4th column (the camera's offset from cam0)
  // is folded in as a translation K⁻¹·p4, so that K · lidar_to_cam == P_cam · [Tr; 0 0 0 1].
  std::array<double, 16> lidar_to_cam(int cam) const;
  // 3x3 row-major K = the left 3x3 block of P_cam.
  std::array<double, 9> intrinsics(int cam) const;
  // P_cam as written (3x4 row-major).
  std::array<double, 12> projection(int cam) const;
  // LiDAR -> rectified cam0 as 4x4: Tr, or R0_rect · Tr_velo_to_cam.
  std::array<double, 16> velo_to_rect() const;

  // Throws naming `source` and `key` when the entry is absent.
  const std::vector<double>& at(const std::string& key) const;
  bool has(const std::string& key) const { return entries.count(key) > 0; }
};

// Parses `KEY: v0 v1 ...` lines; blank lines and a missing final newline are fine. Known keys are
// checked for their value count (P0..P3, Tr, Tr_velo_to_cam, Tr_imu_to_velo: 12; R0_rect: 9).
// Throws naming the file and line for a malformed line or value.
KittiCalib read_kitti_calib(const std::string& path);
KittiCalib parse_kitti_calib(const std::string& text, const std::string& source);

// "image_2" -> 2 (image_0..image_3 are the four KITTI cameras). Throws for any other name.
int kitti_camera_index(const std::string& camera_name);

}  // namespace limoe::data

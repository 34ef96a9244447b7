// Per-laser calibration of a Velodyne sensor (the db.xml-derived YAML that Robo3D's snow
// simulation reads, e.g. 20171102_64E_S3.yaml), parsed by a small reader of that regular layout.
// Not for: general YAML (no YAML library is used) or intrinsic range corrections of raw packets.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::corrupt {

struct LaserInfo {
  int64_t laser_id = 0;
  double vert_correction = 0.0;   // elevation [rad]
  double rot_correction = 0.0;    // azimuth offset [rad]
  double focal_distance = 0.0;    // [m] as stored (Robo3D multiplies by 100)
  double focal_slope = 0.0;
  double min_intensity = 0.0;     // 0 when the entry has none
};

struct LaserCalibration {
  std::string path;
  std::vector<LaserInfo> lasers;  // in file order (by laser_id)

  // Index into `lasers` of the laser whose elevation is closest to `elevation` [rad].
  size_t nearest_by_elevation(double elevation) const;
};

// Reads "lasers:" (a list of flow mappings "- {key: value, ...}", possibly wrapped over lines)
// and "num_lasers: N". Throws naming the file and the problem (missing keys, count mismatch).
LaserCalibration read_laser_calibration(const std::string& path);
LaserCalibration parse_laser_calibration(const std::string& text, const std::string& origin);

}  // namespace limoe::corrupt

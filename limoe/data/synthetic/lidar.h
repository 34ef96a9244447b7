// A spinning multi-beam LiDAR ray-cast into a SceneSnapshot: beams over a vertical field of view,
// azimuth columns, range noise, dropout, per-class intensity and ring ids, in the storage order of
// the real sensor (ring by ring top beam first, or column by column).
// Not for: file formats or coordinate conventions of datasets (world.h decides those).
#pragma once

#include <cstdint>
#include <vector>

#include "limoe/data/synthetic/tracer.h"

namespace limoe::data::synthetic {

struct LidarModel {
  int beams = 32;
  double fov_up = 0.1745, fov_down = -0.5236;  // radians, elevation of the top / bottom beam
  int azimuth_steps = 1084;
  double max_range = 70, min_range = 0.9;
  double range_noise = 0.02;   // sigma (m) of the Gaussian range error
  double dropout = 0.05;       // probability that a return is lost
  // false: ring by ring, top beam first, ring 0 = top (HDL-64E / SemanticKITTI files);
  // true: firing column by column, ring 0 = bottom beam (HDL-32E / nuScenes files).
  bool column_major = true;
};

// Returns in the sensor's own frame (x forward, y left, z up), in storage order.
struct LidarReturns {
  std::vector<float> points;      // N * 4: x, y, z, intensity in [0, 1]
  std::vector<int32_t> ring;      // N
  std::vector<uint8_t> raw_class; // N
  std::vector<uint16_t> instance; // N (0 for stuff)
  size_t size() const { return ring.size(); }
};

// Elevation (radians) of beam b, b = 0 the top beam.
double beam_elevation(const LidarModel& m, int b);

// Casts every beam x column from `sensor_to_scene`. Deterministic in (snapshot, model, pose,
// seed) and independent of the number of threads (each ray draws from its own counter-based
// random stream and writes its own slot).
LidarReturns scan_lidar(const SceneSnapshot& snapshot, const LidarModel& model, const Rigid& sensor_to_scene,
                        uint64_t seed);

}  // namespace limoe::data::synthetic

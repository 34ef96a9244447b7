// Pinhole cameras of the synthetic world: one ray per pixel centre into a SceneSnapshot, giving an
// RGB image (class colour x procedural texture x sun shading, haze, sensor noise) and the raw class
// of the same surface per pixel, so image and mask agree exactly.
// Not for: image files (writer_*.cc) or camera calibration of real datasets.
#pragma once

#include <cstdint>
#include <vector>

#include "limoe/data/synthetic/tracer.h"

namespace limoe::data::synthetic {

struct PinholeCamera {
  int width = 448, height = 224;
  double fx = 320, fy = 320, cx = 224, cy = 112;  // pixel (u, v) covers [u, u+1) x [v, v+1)
  Rigid cam_to_scene;  // camera frame: x right, y down, z forward
  double max_distance = 250;
};

struct CameraImage {
  std::vector<uint8_t> rgb;   // H * W * 3, row-major
  std::vector<uint8_t> mask;  // H * W raw class ids, 0 where the pixel sees no object (sky)
};

// Deterministic in (snapshot, camera, seed), independent of the number of threads.
CameraImage render_camera(const SceneSnapshot& snapshot, const PinholeCamera& camera, uint64_t seed);

}  // namespace limoe::data::synthetic

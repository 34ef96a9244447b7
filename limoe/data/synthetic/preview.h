// Pictures of generated scans for docs and eyeballing: a bird's-eye view of the points coloured by
// class, and a camera image stacked over its colour-coded class mask with the LiDAR points drawn in.
// Not for: training inputs or dataset files (the writers), nor for real datasets' scans.
#pragma once

#include <cstdint>
#include <vector>

#include "limoe/data/synthetic/world.h"

namespace limoe::data::synthetic {

// PNG bytes of a size_px x size_px top view, ego forward pointing up, half_extent_m metres from the
// sensor to each edge, with a class legend.
std::vector<uint8_t> render_bev_png(const SyntheticFrame& frame, const SyntheticOptions& options,
                                    double half_extent_m = 50, int size_px = 900);

// PNG bytes: camera `camera` of the frame (top), its class mask in the display colours with the
// LiDAR points that project into it (bottom).
std::vector<uint8_t> render_camera_preview_png(const SyntheticFrame& frame, int camera);

}  // namespace limoe::data::synthetic

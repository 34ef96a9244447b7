// The released SemanticKITTI-C layout (Robo3D): <root>/velodyne/NNNNNN.bin + labels/NNNNNN.label,
// with no sequences/ level. Not for: the sequences/ layout (kitti_reader.h).
#pragma once

#include <memory>
#include <string>

#include "limoe/data/dataset.h"

namespace limoe::data {

// True when `root` has velodyne/ and no sequences/.
bool is_flat_kitti_layout(const std::string& root);

// Opens the flat layout; every scan must have its label file (checked here, naming the file).
// Robo3D writes the raw ids 21 (fog), 22 (snow), 23 (crosstalk) on corrupted points (41-43 in
// nuScenes-C), which no label map knows: they read as ignore (docs/formats.md §3).
std::unique_ptr<Dataset> open_flat_kitti(const std::string& root, const std::string& label_map);

}  // namespace limoe::data

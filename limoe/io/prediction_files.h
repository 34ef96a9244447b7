// Writing predictions: SemanticKITTI .label files (train ids back to raw ids through the label
// map's inverse), nuScenes-lidarseg uint8 .bin files and coloured PLY point clouds. Not for: reading datasets (limoe/data) or pictures
// (limoe/viz).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

#include "limoe/data/label_map.h"

namespace limoe::io {

// Raw id for every train id 0..C-1 and, at index C, for ignore. Among the raw ids a class
// collects, the one whose raw name is the class name (or ends in ".<class name>") wins, else the
// smallest; this reproduces semantic-kitti-api's learning_map_inv (e.g. other-vehicle -> 20, not
// 13 bus). Ignore -> the smallest raw id mapped to ignore. Throws naming the map when a class has
// no raw id.
std::vector<int64_t> inverse_label_map(const data::LabelMap& labels);

// train_ids: [N] integer train ids in [0, C]. Writes N uint32 (raw id in the lower 16 bits,
// instance 0) atomically. Throws naming the file when an id is outside the inverse.
void write_kitti_label_file(const std::string& path, const at::Tensor& train_ids, const std::vector<int64_t>& inverse);

// nuScenes-lidarseg prediction file: train_ids [N] integer in [0, table.size()); writes N uint8
// table[train id] (the challenge class ids 1..16) atomically. Throws naming the file when an id is
// outside the table or a table entry is not in 1..255.
void write_nuscenes_lidarseg_file(const std::string& path, const at::Tensor& train_ids, const std::vector<int64_t>& table);

// points: [N, >= 3] float (x, y, z used); colours: [N, 3] uint8 RGB. Binary little-endian PLY:
// "element vertex N" with float x, y, z and uchar red, green, blue; written atomically.
void write_ply(const std::string& path, const at::Tensor& points, const at::Tensor& colours);

}  // namespace limoe::io

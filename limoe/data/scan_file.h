// One scan file of any supported format into a Scan, chosen by extension: KITTI .bin, nuScenes
// .pcd.bin, .pcd, .ply, .npy. Not for: labels or dataset folders (the dataset readers).
#pragma once

#include <string>
#include <vector>

#include "limoe/data/point_columns.h"
#include "limoe/data/scan.h"

namespace limoe::data {

// The intensity given to every point of a file without one (xyz-only .pcd / .ply / .npy):
// 0, the value of an unreflective return in both conventions the models were trained on (KITTI
// remission 0..1, nuScenes intensity 0..255); docs/formats.md §4.
inline constexpr float kMissingIntensity = 0.0f;

// Extensions read_scan_file() understands, longest first: .pcd.bin .bin .pcd .ply .npy.
const std::vector<std::string>& scan_file_extensions();
bool is_scan_file_name(const std::string& path);
// The file name without its scan extension ("x.pcd.bin" -> "x", "000001.npy" -> "000001").
std::string scan_file_stem(const std::string& path);
// "kitti .bin", "nuscenes .pcd.bin", "pcd", "ply" or "npy"; throws for other names.
std::string scan_file_format(const std::string& path);

// Points [N, 4] (x, y, z, intensity or kMissingIntensity), ring when the file has one; id = stem,
// source = path. Throws naming the file (unknown extension, reader errors).
Scan read_scan_file(const std::string& path);

// A reader's columns as a Scan (intensity filled when absent).
Scan scan_from_columns(PointColumns columns, const std::string& path);

}  // namespace limoe::data

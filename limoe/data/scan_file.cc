// read_scan_file(): one dispatch by extension over the single-scan readers.
#include "limoe/data/scan_file.h"

#include <ATen/ATen.h>

#include <filesystem>
#include <stdexcept>

#include "limoe/data/kitti_reader.h"
#include "limoe/data/npy_reader.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/pcd_reader.h"
#include "limoe/data/ply_reader.h"

namespace limoe::data {
namespace {

bool name_ends_with(const std::string& s, const std::string& tail) {
  return s.size() > tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

std::string matching_extension(const std::string& path) {
  const std::string name = std::filesystem::path(path).filename().string();
  for (const auto& ext : scan_file_extensions())
    if (name_ends_with(name, ext)) return ext;
  return "";
}

}  // namespace

const std::vector<std::string>& scan_file_extensions() {
  static const std::vector<std::string> kExt{".pcd.bin", ".bin", ".pcd", ".ply", ".npy"};
  return kExt;
}

bool is_scan_file_name(const std::string& path) { return !matching_extension(path).empty(); }

std::string scan_file_stem(const std::string& path) {
  const std::string name = std::filesystem::path(path).filename().string();
  const std::string ext = matching_extension(path);
  return name.substr(0, name.size() - ext.size());
}

std::string scan_file_format(const std::string& path) {
  const std::string ext = matching_extension(path);
  if (ext == ".pcd.bin") return "nuscenes .pcd.bin";
  if (ext == ".bin") return "kitti .bin";
  if (!ext.empty()) return ext.substr(1);
  throw std::runtime_error(path + ": not a scan file (expected *.bin, *.pcd.bin, *.pcd, *.ply or *.npy)");
}

Scan scan_from_columns(PointColumns columns, const std::string& path) {
  const int64_t n = columns.xyz.size(0);
  Scan s;
  s.points = at::empty({n, 4}, at::kFloat);
  s.points.narrow(1, 0, 3).copy_(columns.xyz);
  if (columns.intensity.defined()) s.points.select(1, 3).copy_(columns.intensity);
  else s.points.select(1, 3).fill_(kMissingIntensity);
  s.ring = columns.ring;
  s.source = path;
  s.id = scan_file_stem(path);
  return s;
}

Scan read_scan_file(const std::string& path) {
  const std::string format = scan_file_format(path);
  Scan s;
  if (format == "nuscenes .pcd.bin") s = read_nuscenes_pcd_bin(path);
  else if (format == "kitti .bin") s = read_kitti_scan(path);
  else if (format == "pcd") return scan_from_columns(read_pcd_file(path), path);
  else if (format == "ply") return scan_from_columns(read_ply_file(path), path);
  else return scan_from_columns(read_npy_file(path), path);
  s.id = scan_file_stem(path);
  return s;
}

}  // namespace limoe::data

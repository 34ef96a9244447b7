// Helpers for the reader tests: histograms, tiny YAML label blocks, the mmdet3d derived calibration
// JSONs, and small KITTI/nuScenes datasets written into scratch folders.
// Not for: the synthetic world (limoe/data/synthetic*) or any library code path.
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "limoe/data/kitti_calib.h"
#include "limoe/data/scan.h"

namespace limoe::test {

std::map<int64_t, int64_t> id_histogram(const at::Tensor& ids);

// The `key: value` lines of one top-level block of a flat YAML file (e.g. "learning_map"),
// values as written (quotes stripped). Enough for semantic-kitti.yaml and Robo3D nuscenes.yaml.
std::map<int64_t, std::string> yaml_block(const std::filesystem::path& path, const std::string& block);

// Writes raw little-endian bytes.
void write_bytes(const std::filesystem::path& path, const void* data, size_t size);
void write_text(const std::filesystem::path& path, const std::string& text);
void write_floats(const std::filesystem::path& path, const std::vector<float>& values);

// A KittiCalib with P0..P3 from cams.CAMi.cam2img, R0_rect and Tr_velo_to_cam of an mmdet3d
// derived KITTI calib JSON (object-calib convention).
data::KittiCalib kitti_calib_from_derived_json(const std::filesystem::path& json_path);

// Cameras of the derived nuScenes demo JSON: K = cam2img, lidar_to_cam = lidar2cam (mmdet3d's full
// chain), size from `width`/`height`.
std::vector<data::Camera> nuscenes_demo_cameras(const std::filesystem::path& json_path, int64_t width,
                                                int64_t height);

// 4x4 row-major from a JSON nested list in the derived files.
std::array<double, 16> mat4_from_json_file(const std::filesystem::path& json_path,
                                           const std::vector<std::string>& keys);

// A tiny nuScenes-layout dataset, with numbers chosen so the chain can be checked by hand:
// ego at (10, 0, 0) at LiDAR time and (10.5, 0, 0) at camera time (yaw 0); LiDAR at ego (1, 0, 1.8)
// rotated -90° about z (x right, y forward); CAM_FRONT at ego (1.5, 0, 1.5) looking along ego +x,
// K = [100 0 64; 0 100 32; 0 0 1], 128x64 PNG with a .mask.png of lidarseg ids.
// Point 0 of sample 0 is LiDAR (-2, 19, -0.3) = global (30, 2, 1.5) = camera (-2, 0, 18).
struct TinyNuScenes {
  std::filesystem::path root;
  std::string version = "v1.0-mini";
  std::vector<std::string> sample_tokens;
  std::vector<std::string> lidar_tokens;
  int64_t points_per_scan = 64;
  std::vector<uint8_t> lidarseg_ids;  // raw ids written for every scan (cycled)
};
TinyNuScenes write_tiny_nuscenes(const std::filesystem::path& root);

// A tiny SemanticKITTI-layout dataset: sequences/07 with 2 scans of 10 points, labels (raw 40, 10,
// 0, 48, 50 cycled, instance 3 in the high bits), image_2 PNG 64x32 + .mask.png, calib.txt with
// P2 = [100 0 32 10; 0 100 16 0; 0 0 1 0], Tr = axis swap (lidar x fwd -> camera z).
std::filesystem::path write_tiny_kitti(const std::filesystem::path& root);

}  // namespace limoe::test

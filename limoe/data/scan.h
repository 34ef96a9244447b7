// Scan and Batch: the data model every reader produces and every stage consumes.
// Not for: reading files (see kitti_reader.h, nuscenes_reader.h) or views (see limoe/geometry/).
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace limoe::data {

// A pinhole camera that sees the scan.
struct Camera {
  std::string name;             // e.g. "CAM_FRONT" or "image_2"
  std::string image_path;       // file the image was read from ("" when generated in memory)
  std::string token;            // nuScenes camera sample_data token ("" for other layouts): names
                                // SLidR's / LiMoE's precomputed superpixel PNG of this image
  at::Tensor image;             // [H, W, 3] uint8 RGB (may be undefined when not loaded)
  at::Tensor class_mask;        // [H, W] int64 train ids (synthetic world only; else undefined)
  int64_t width = 0;
  int64_t height = 0;
  std::array<double, 9> intrinsics{};   // 3x3 row-major K
  std::array<double, 16> lidar_to_cam{};// 4x4 row-major, full chain incl. ego motion (nuScenes)
};

// One LiDAR sweep with everything known about it.
struct Scan {
  at::Tensor points;            // [N, 4] float32: x, y, z, intensity
  at::Tensor ring;              // [N] int64 beam id (undefined when the format has none)
  at::Tensor labels;            // [N] int64 train ids; ignore = num_classes (undefined: unlabeled)
  std::vector<Camera> cameras;
  std::optional<std::array<double, 16>> ego_pose;  // 4x4 ego->global at lidar time
  std::string source;           // path or token, for error messages
  std::string id;               // stable identifier, e.g. "00/000123" or a sample token

  int64_t num_points() const { return points.defined() ? points.size(0) : 0; }
  bool has_labels() const { return labels.defined(); }
  bool has_ring() const { return ring.defined(); }
};

// Several scans concatenated point-wise, each per-point row tagged with its scan's index.
struct Batch {
  at::Tensor points;            // [P, 4] float32
  at::Tensor batch_index;       // [P] int64 in [0, B)
  at::Tensor labels;            // [P] int64 (undefined when any scan is unlabeled)
  at::Tensor ring;              // [P] int64 (undefined when any scan has none)
  std::vector<int64_t> offsets; // B + 1 prefix sums of point counts: scan b owns [off[b], off[b+1])
  std::vector<Scan> scans;      // the originals (cameras, sources)

  int64_t size() const { return static_cast<int64_t>(scans.size()); }
  int64_t num_points() const { return offsets.empty() ? 0 : offsets.back(); }
};

// Concatenate scans into a Batch (MinkowskiEngine convention: a batch-index column per point).
Batch collate(std::vector<Scan> scans);

// Throws std::runtime_error naming scan.source when the scan's tensors are inconsistent
// (shapes, dtypes, NaN/Inf points, label count != point count, labels out of range).
void validate_scan(const Scan& scan, int64_t num_classes);

}  // namespace limoe::data

// Helpers for the synthetic-world tests: a slow per-point projection of LiDAR points into a
// camera's class mask (the independent reference for LiDAR <-> camera consistency).
// Not for: library code; the projection op under test elsewhere lives in limoe/geometry/.
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>

#include "limoe/data/scan.h"

namespace limoe::test {

struct MaskAgreement {
  int64_t projected = 0;  // points in front of the camera (depth > 1 m) that land inside the image
  int64_t agree = 0;      // ... whose mask pixel has the point's label
  double rate() const { return projected > 0 ? static_cast<double>(agree) / projected : 0.0; }
};

// points [N, 4] float32, labels [N] int64 train ids, camera.class_mask [H, W] int64 train ids.
// Projects with K = camera.intrinsics and the given 4x4 row-major lidar -> camera transform.
MaskAgreement mask_agreement(const at::Tensor& points, const at::Tensor& labels, const data::Camera& camera,
                             const std::array<double, 16>& lidar_to_cam);

}  // namespace limoe::test

// Scans for the corruption tests: the real SemanticKITTI fixture frame (rings recovered on the
// full scan, then optionally thinned), small ring-structured synthetic scans, and contexts.
// Not for: library code, or the synthetic world (limoe/data/synthetic*).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "limoe/corrupt/corruption.h"
#include "limoe/data/label_map.h"
#include "limoe/data/scan.h"

namespace limoe::test {

std::shared_ptr<const data::LabelMap> kitti_label_map();
// Laser calibration of the Robo3D fixture (20171102_64E_S3.yaml).
std::shared_ptr<const corrupt::LaserCalibration> hdl64_calibration();
corrupt::CorruptionContext kitti_context(bool with_calibration = false);

// squeezesegv3 seq 00 frame 0 (124 668 points) with train-id labels and rings recovered by the
// azimuth-wrap rule on the full scan; `stride` > 1 keeps every stride-th point (ring kept).
data::Scan real_kitti_scan(int64_t stride = 1, bool keep_ring = true);

// A 64-ring scan: `per_ring` points per ring over 360°, ring r at elevation +2° − r·(26/63)°, all
// hitting a flat ground 1.73 m below the sensor or a 20 m cylinder wall. Labels: ground rows are
// "road", walls "building"; `cars` points near azimuth 0 are "car". Deterministic.
data::Scan ring_scan(int64_t per_ring, int64_t cars = 0);

// label -> count.
std::map<int64_t, int64_t> label_counts(const data::Scan& scan);
// Row i of the points as 4 floats.
std::vector<float> point_row(const data::Scan& scan, int64_t i);
// True when the two tensors have equal shape, dtype and bytes.
bool same_bits(const at::Tensor& a, const at::Tensor& b);

}  // namespace limoe::test

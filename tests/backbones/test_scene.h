// A small procedurally ray-cast, labelled LiDAR scan for the backbone tests (road, sidewalk,
// building walls, cars, poles). Not for: anything outside tests (the real synthetic world is
// limoe/data/synthetic*).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <nlohmann/json_fwd.hpp>

#include "backbones/backbone.h"

namespace limoe::test {

constexpr int64_t kSceneClasses = 5;  // road, sidewalk, building, car, pole
constexpr int64_t kBeams = 32;         // the test sensor: 32 beams over [kDown, kUp] degrees
constexpr double kUp = 10.0, kDown = -30.0;

struct TestScan {
  at::Tensor points;  // [N, 4] float32
  at::Tensor labels;  // [N] int64 in [0, kSceneClasses)
  at::Tensor rows;    // [N] int64: the beam (range-image row) that produced the point
  at::Tensor cols;    // [N] int64: the azimuth step (range-image column)
};

// A spinning LiDAR at the origin: `beams` rows evenly inside [fov_down, fov_up] (pixel centres
// of a range image with `beams` rows) and `azimuths` columns; `seed` moves the objects.
TestScan make_scan(int64_t beams, int64_t azimuths, double fov_up, double fov_down, uint64_t seed);

// Concatenate scans into a BackboneInput (batch index per point).
backbones::BackboneInput make_input(const std::vector<TestScan>& scans);

// The base config of a net (configs/_base_/models/<file>) resolved, as the backbone object.
nlohmann::json base_backbone_config(const std::string& file);

// Paper base config of `net` ("minkunet34", "spvcnn34", "frnet") at width 0.25 with one block
// per level, kSceneClasses classes, cubic 0.25 m voxels / a 32 x 120 range image.
nlohmann::json tiny_backbone_config(const std::string& net);

// Mean IoU over the classes present in target or prediction (independent of limoe/metrics).
double mean_iou(const at::Tensor& pred, const at::Tensor& target, int64_t num_classes);

}  // namespace limoe::test

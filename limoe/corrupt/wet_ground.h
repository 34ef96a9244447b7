// Wet ground (Robo3D "wet_ground", LiMoE's "Rain"): a water film on the ground reflects the beam
// away (Hahner et al., CVPR 2022 ground-water model), so ground returns get darker and those
// below the sensor's noise floor disappear.
// Not for: rain drops in the air or spray (not part of Robo3D).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct WetGroundParams {
  double water_height = 0.0002;     // [m]
  double pavement_depth = 0.0012;   // [m]; film fraction f = clip(water_height / pavement_depth, 0, 1)
  double noise_floor = 0.3;
  double power_factor = 15.0;
  int64_t min_ground_points = 1000; // fewer ground points: the scan is returned unchanged
  std::vector<std::string> ground_classes;  // looked up in the label map
};

// docs/formats.md §3.1 row 2. Water height 0.2 / 1.0 / 1.2 mm for both; noise floor SemanticKITTI-C
// 0.3 / 0.3 / 0.7, nuScenes-C 0.2 / 0.3 / 0.7. Ground: SemanticKITTI road, parking, sidewalk,
// other-ground; nuScenes driveable_surface, other_flat, sidewalk.
WetGroundParams wet_ground_params(Benchmark benchmark, Severity severity);

// Needs labels. Output order: all non-ground points in input order, then the kept ground points
// (as Robo3D). Kept ground points keep their labels; their intensity never increases.
TrackedScan wet_ground(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context);
TrackedScan wet_ground_with(const data::Scan& scan, const WetGroundParams& params, const CorruptionContext& context);

}  // namespace limoe::corrupt

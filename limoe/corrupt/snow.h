// Snow (Robo3D "snow"): snowfall simulation after Hahner et al., CVPR 2022. Every beam of every
// laser channel is traced through a plane of snowflakes; flakes that occlude part of the beam add
// their own echo, the strongest echo wins (it may be a flake: the point moves and becomes
// ignore), and returns below the sensor's noise floor are dropped.
// Not for: generating the flake planes (snow_particles.h) or fog (fog.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct SnowParams {
  double snowfall_rate = 0.5;       // [mm/h]
  double terminal_velocity = 2.0;   // [m/s]
  double beam_divergence = 0.003;   // full opening angle of one beam [rad]
  double noise_floor = 0.7;
  double power_factor = 15.0;
  double tau_h = 10e-9;             // pulse half-power width [s] (HDL-64 S1 datasheet, as Robo3D)
  double domain_radius = 80.0;      // flakes are sampled within this range [m]
  int64_t num_patterns = 64;        // flake planes, shuffled over the channels per scan
  uint64_t pattern_seed = 42;       // the planes are fixed for a parameter set (as Robo3D's .npy files)
  int64_t min_ground_points = 100;  // fewer: no noise-floor removal
  // Robo3D reuses the flake constant 0.9·I_max/β₀ for the hard target of a beam once any flake
  // occludes it (the variable is overwritten in its loop). That makes the target echo fall as
  // 1/r², and it is what produced the published SemanticKITTI-C / nuScenes-C sets, so it is the
  // default; false gives the physically intended target echo I_adjusted·ratio.
  bool robo3d_target_power = true;
  std::vector<std::string> ground_classes;  // for the noise floor estimate
};

// docs/formats.md §3.1 row 3: snowfall 0.5 / 1.0 / 2.5 mm/h, terminal velocity 2.0 / 1.6 / 1.6 m/s,
// both benchmarks; beam divergence 0.003 rad, noise floor 0.7 (§3.2 item 3).
SnowParams snow_params(Benchmark benchmark, Severity severity);

// Needs labels (ground classes). Uses context.laser_calibration when set; the ring of each point
// is its channel (recovered from azimuth wrap-around when the scan has none).
TrackedScan snow(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context);
TrackedScan snow_with(const data::Scan& scan, const SnowParams& params, uint64_t seed, const CorruptionContext& context);

}  // namespace limoe::corrupt

// Fog (Robo3D "fog"): the physics-based fog model of Hahner et al., ICCV 2021 — attenuation of
// the hard-target return plus a soft-target (fog backscatter) return that may win the echo.
// Not for: computing the integral tables (fog_tables.h) or other weather (snow.h, wet_ground.h).
#pragma once

#include <cstdint>
#include <vector>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct FogParams {
  double beta = 0.008;                 // backscattering coefficient β [1/sr]
  std::vector<double> alphas = {0.0, 0.005, 0.01, 0.02, 0.03, 0.06};  // α drawn uniformly per scan
  double gamma = 1e-6;                 // hard-target reflectivity Γ; β₀ = Γ/π
  double noise = 10.0;                 // fog points scaled by r / U(r - noise, r + noise) (variant v1)
  // Robo3D's hard step rounds the attenuated intensity. The nuScenes-C script does (intensity in
  // [0, 255]); the SemanticKITTI-C script does not (rounding [0, 1] remission would zero it and
  // turn almost every point into fog). See docs/robustness.md.
  bool round_hard_step = false;
};

// docs/formats.md §3.1 row 1: β = 0.008 / 0.05 / 0.2 for both benchmarks.
FogParams fog_params(Benchmark benchmark, Severity severity);

// Per scan: α ~ U(alphas). Hard step I ← exp(-2αr)·I. Soft step per point, with the table entry
// (d_fog, R) of its range: I_fog = R·I_orig·r²·β/β₀; when I_fog > I the point moves along its ray
// to d_fog·r/U(r-10, r+10) with intensity I_fog and becomes ignore.
TrackedScan fog(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context);
TrackedScan fog_with(const data::Scan& scan, const FogParams& params, uint64_t seed, const CorruptionContext& context,
                     double* alpha_used = nullptr);

}  // namespace limoe::corrupt

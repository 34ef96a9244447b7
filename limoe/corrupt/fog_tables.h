// Integral lookup tables of the fog model of Hahner et al. (ICCV 2021), computed by our own
// numerical integration and cached in memory per attenuation α.
// Not for: applying fog to a scan (fog.h).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace limoe::corrupt {

// The sensor and fog constants of the model (Robo3D / Hahner defaults).
struct FogModel {
  double tau_h = 20e-9;      // half-power pulse width [s]
  double r_1 = 0.9;          // receiver FOV starts to cover the transmitted beam [m]
  double r_2 = 1.0;          // receiver FOV fully covers the transmitted beam [m]
  double r_max = 200.0;      // table range: r_0 in [0, r_max] ...
  double step = 0.1;         // ... in steps of `step` [m]
  int64_t num_candidates = 2000;  // R candidates linspace(0, r_max, n) for the response peak
};

// For every hard-target range r_0 = k·step: the range of the strongest fog (soft-target) return
// and that return's integral, i.e. max over R <= r_0 of
//   I(R) = ∫_0^{2τ_h} sin²(π t / (2τ_h)) · e^{-2α(R - ct/2)} · ξ(R - ct/2) / (R - ct/2)² dt,
// where ξ is the linear receiver/transmitter overlap (0 below r_1, 1 above r_2). The Heaviside
// step H(r_0 - R + ct/2) of the paper is always 1 for R <= r_0, so I(R) does not depend on r_0 and
// the table is a running maximum over R. The backscattering β cancels out of the table (Robo3D
// divides the response by C_A·P_0·β), so the same table serves every severity.
struct FogTable {
  double alpha = 0.0;
  double step = 0.1;
  std::vector<double> distance;  // [K] range of the fog return [m]
  std::vector<double> integral;  // [K] integral value [s/m²]

  // Entry for hard-target range r (rounded to the step, clamped to the table end, as Robo3D's
  // `min(round(r, 1), 200)`).
  size_t index(double r) const;
};

// I(R) for one candidate R (composite Simpson in range space, split at r_1 and r_2).
double fog_soft_integral(double range, double alpha, const FogModel& model = FogModel{});

// Builds the table from scratch (about 2000 integrals; a few milliseconds).
FogTable compute_fog_table(double alpha, const FogModel& model = FogModel{});

// Cached table for this α with the default model (thread-safe, built on first use).
std::shared_ptr<const FogTable> fog_table(double alpha);

}  // namespace limoe::corrupt

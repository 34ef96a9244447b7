// Motion blur (Robo3D "motion_blur"): one global translation per scan plus per-point jitter.
// Not for: ego-motion compensation or rolling-shutter de-skewing.
#pragma once

#include <cstdint>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct MotionBlurParams {
  double trans_std = 0.2;  // σ [m] of the global translation t ~ N(0, σ) per axis
};

// docs/formats.md §3.1 row 4. SemanticKITTI-C: 0.20 / 0.25 / 0.30. nuScenes-C: 0.20 light; moderate and
// heavy are not stated in the Robo3D repo, we use 0.25 / 0.30 (the SemanticKITTI-C steps).
MotionBlurParams motion_blur_params(Benchmark benchmark, Severity severity);

// t ~ N(0, σ)³ added to every point, then per-point jitter x, y ~ N(0, 0.1σ), z ~ N(0, 0.05σ),
// each clipped to ±3σ. Labels, ring and intensity are unchanged.
TrackedScan motion_blur(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context);
TrackedScan motion_blur_with(const data::Scan& scan, const MotionBlurParams& params, uint64_t seed,
                             const CorruptionContext& context);

}  // namespace limoe::corrupt

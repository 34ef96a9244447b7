// Crosstalk (Robo3D "crosstalk"): a fraction of points gets Gaussian noise on all four features
// and is relabelled ignore, as returns from another LiDAR would be.
// Not for: per-point range noise of the whole scan (that is motion blur's jitter).
#pragma once

#include <cstdint>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct CrosstalkParams {
  double fraction = 0.006;  // c = int(fraction · N) points, chosen without replacement
  double noise_scale = 3.0; // each of x, y, z, intensity += N(0, 1) · noise_scale
};

// docs/formats.md §3.1 row 6. SemanticKITTI-C: 0.006 / 0.008 / 0.010. nuScenes-C: 0.03 light; moderate
// and heavy are not stated in the Robo3D repo, we use 0.04 / 0.05 (the SemanticKITTI-C steps
// 1 : 4/3 : 5/3 applied to 0.03).
CrosstalkParams crosstalk_params(Benchmark benchmark, Severity severity);

TrackedScan crosstalk(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context);
TrackedScan crosstalk_with(const data::Scan& scan, const CrosstalkParams& params, uint64_t seed,
                           const CorruptionContext& context);

}  // namespace limoe::corrupt

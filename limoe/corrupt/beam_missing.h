// Beam missing (Robo3D "beam_missing"): all points of randomly drawn beams are deleted.
// Not for: the fixed beam lists of a lower-resolution sensor (cross_sensor.h).
#pragma once

#include <cstdint>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct BeamMissingParams {
  int64_t num_draws = 16;   // beam ids drawn WITH replacement, so fewer distinct beams may go
  int64_t first_beam = 4;   // draws are uniform in [first_beam, last_beam]
  int64_t last_beam = 58;
};

// docs/formats.md §3.1 row 5 / §3.2 item 5. SemanticKITTI-C: 16 / 32 / 48 draws from 4..58 (64 beams);
// nuScenes-C: 8 / 16 / 24 draws from 2..28 (32 beams).
BeamMissingParams beam_missing_params(Benchmark benchmark, Severity severity);

// Ring ids come from scan.ring, or are recovered by azimuth wrap-around (KITTI) when absent.
TrackedScan beam_missing(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context);
TrackedScan beam_missing_with(const data::Scan& scan, const BeamMissingParams& params, uint64_t seed,
                              const CorruptionContext& context);
// The beam ids beam_missing() draws for this seed (with repeats), for tests and reports.
std::vector<int64_t> beam_missing_draws(const BeamMissingParams& params, uint64_t seed);

}  // namespace limoe::corrupt

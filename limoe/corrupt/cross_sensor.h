// Cross-sensor (Robo3D "cross_sensor"): a sensor with fewer beams, simulated by deleting a fixed
// beam list and then keeping every 2nd remaining point.
// Not for: random beam loss (beam_missing.h).
#pragma once

#include <cstdint>
#include <vector>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

// The beam ids deleted at this severity, written out literally from docs/formats.md §3.2 item 8
// (64-beam: 16 / 32 / 48 beams; 32-beam nuScenes: 8 / 16 / 24 beams).
const std::vector<int64_t>& cross_sensor_beams(Benchmark benchmark, Severity severity);

// Deletes the points of cross_sensor_beams(), then keeps points 0, 2, 4, ... of the rest.
// Deterministic: the seed is unused.
TrackedScan cross_sensor(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context);
TrackedScan cross_sensor_with(const data::Scan& scan, const std::vector<int64_t>& beams_removed,
                              const CorruptionContext& context);

}  // namespace limoe::corrupt

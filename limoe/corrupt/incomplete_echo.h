// Incomplete echo (Robo3D "incomplete_echo"): dark vehicle surfaces return too little light, so
// a share of each vehicle class's points is deleted.
// Not for: deleting whole objects or classes other than vehicles.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct IncompleteEchoParams {
  double drop_ratio = 0.75;          // int(drop_ratio · count) points of each class are deleted
  int64_t min_points = 10;           // classes with <= min_points points are left alone
  std::vector<std::string> classes;  // vehicle class names, looked up in the label map
};

// docs/formats.md §3.1 row 7 / §3.2 item 7: 0.75 / 0.85 / 0.95 for both benchmarks. Classes:
// SemanticKITTI car, bicycle, motorcycle, truck, other-vehicle; nuScenes bicycle, bus, car,
// construction_vehicle, motorcycle, trailer, truck.
IncompleteEchoParams incomplete_echo_params(Benchmark benchmark, Severity severity);

// Needs labels. Remaining points keep their labels (no point is relabelled).
TrackedScan incomplete_echo(const data::Scan& scan, Severity severity, uint64_t seed,
                            const CorruptionContext& context);
TrackedScan incomplete_echo_with(const data::Scan& scan, const IncompleteEchoParams& params, uint64_t seed,
                                 const CorruptionContext& context);

}  // namespace limoe::corrupt

// The eight Robo3D corruptions by name, in the benchmark's order, with one entry point each.
// Not for: writing corrupted datasets (corrupt_dataset.h) or robustness metrics (metrics/robustness.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "limoe/corrupt/corruption.h"

namespace limoe::corrupt {

struct CorruptionInfo {
  std::string name;       // folder name in SemanticKITTI-C / nuScenes-C, e.g. "wet_ground"
  std::string group;      // "weather", "external" or "sensor" (docs/formats.md §3.1)
  std::string parameter;  // what the severity changes, for reports
  CorruptionFn apply;     // tracked form; apply_corruption() returns only the scan
  bool needs_labels;      // selects points by semantic class
};

// fog, wet_ground, snow, motion_blur, beam_missing, crosstalk, incomplete_echo, cross_sensor.
std::vector<std::string> corruption_names();
const std::vector<CorruptionInfo>& corruptions();
// Throws std::invalid_argument listing the valid names when `name` is unknown.
const CorruptionInfo& find_corruption(const std::string& name);

// The corruption `name` at `severity` with its own random stream seeded by `seed`.
data::Scan apply_corruption(const std::string& name, const data::Scan& scan, Severity severity, uint64_t seed,
                            const CorruptionContext& context);
TrackedScan apply_corruption_tracked(const std::string& name, const data::Scan& scan, Severity severity,
                                     uint64_t seed, const CorruptionContext& context);

// Human-readable parameter value of a setting, e.g. "beta=0.05" (for logs and reports).
std::string describe_setting(const std::string& name, Severity severity, Benchmark benchmark);

}  // namespace limoe::corrupt

// Shared vocabulary of the Robo3D corruptions: severities, the benchmark whose parameter table is
// used (SemanticKITTI-C or nuScenes-C), the context a corruption needs, and the result type that
// remembers where every output point came from.
// Not for: the corruptions themselves (one file each), the registry or dataset writing.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "limoe/data/label_map.h"
#include "limoe/data/scan.h"

namespace limoe::corrupt {

struct LaserCalibration;  // laser_calibration.h

// The three Robo3D severity levels (the folder names are "light", "moderate", "heavy").
enum class Severity { kLight = 0, kModerate = 1, kHeavy = 2 };
constexpr int kNumSeverities = 3;

std::string severity_name(Severity severity);
// Accepts "light"/"moderate"/"heavy" (also "1"/"2"/"3"); throws naming the text otherwise.
Severity parse_severity(const std::string& text);
std::vector<Severity> all_severities();

// Which column of docs/formats.md §3.1 the parameters come from.
enum class Benchmark { kSemanticKittiC, kNuScenesC };
std::string benchmark_name(Benchmark benchmark);
Benchmark parse_benchmark(const std::string& text);  // "semantickitti" / "nuscenes" (+"-c")

// What a corruption needs besides the scan. Build it with semantickitti() or nuscenes().
struct CorruptionContext {
  Benchmark benchmark = Benchmark::kSemanticKittiC;
  // Train-id convention of scan.labels: wet ground and incomplete echo pick classes by name,
  // every corruption writes label_map->ignore_index() on the points it corrupts. Required when
  // the scan has labels.
  std::shared_ptr<const data::LabelMap> label_map;
  // Beam count of the sensor: rings are recovered with this count when scan.ring is undefined.
  int64_t num_rings = 64;
  // Full-scale intensity of the scan's 4th column: 1 for KITTI remission, 255 for nuScenes.
  double intensity_full_scale = 1.0;
  // Per-laser calibration used by snow (focal intensity correction, laser elevations); null
  // means "no focal correction" (documented in docs/robustness.md).
  std::shared_ptr<const LaserCalibration> laser_calibration;

  static CorruptionContext semantickitti(std::shared_ptr<const data::LabelMap> labels);
  static CorruptionContext nuscenes(std::shared_ptr<const data::LabelMap> labels);
};

// A corrupted scan plus, for every output point, the index of the input point it derives from.
// No Robo3D corruption creates points out of nothing: fog, snow and crosstalk move existing
// points. The dataset writer uses `source` to keep the original raw label ids of untouched points.
struct TrackedScan {
  data::Scan scan;
  at::Tensor source;  // [M] int64: index into the input scan of output point i
  at::Tensor moved;   // [M] bool: the point was relocated/relabelled (label became ignore)
};

// The signature every corruption implements.
using CorruptionFn = TrackedScan (*)(const data::Scan& scan, Severity severity, uint64_t seed,
                                     const CorruptionContext& context);

namespace detail {

// Float copy of the scan's points as a flat N x 4 buffer (validates shape and dtype).
std::vector<float> points_buffer(const data::Scan& scan, const char* corruption);
// The scan's ring ids ([N] int64), recovered from azimuth wrap-around when the scan has none.
std::vector<int64_t> rings_of(const data::Scan& scan, const CorruptionContext& context);
// The scan's labels as a vector; throws naming the corruption when `required` and absent.
std::vector<int64_t> labels_of(const data::Scan& scan, bool required, const char* corruption);
// Ignore index of the context's label map; throws naming the corruption when the map is absent.
int64_t ignore_index(const CorruptionContext& context, const char* corruption);

// Builds the output scan: points (M x 4 flat), the input index of each output point and the
// moved flags. Labels and ring are gathered from the input; moved points are labelled ignore.
TrackedScan assemble(const data::Scan& input, std::vector<float> points, std::vector<int64_t> source,
                     std::vector<uint8_t> moved, const CorruptionContext& context, const char* corruption,
                     const std::vector<int64_t>* rings = nullptr);

// Appends input point i (its 4 values in the flat buffer `p`) to `out`, and i to `source`: the
// building blocks of assemble() for a corruption that keeps points unmoved.
inline void keep_point(const std::vector<float>& p, size_t i, std::vector<float>& out, std::vector<int64_t>& source) {
  out.insert(out.end(), p.begin() + static_cast<std::ptrdiff_t>(i * 4), p.begin() + static_cast<std::ptrdiff_t>(i * 4 + 4));
  source.push_back(static_cast<int64_t>(i));
}

// mask[b] = 1 for every listed beam id b >= 0 (size: the largest id + 1).
inline std::vector<uint8_t> beam_mask(const std::vector<int64_t>& beams) {
  int64_t largest = -1;
  for (int64_t b : beams) largest = b > largest ? b : largest;
  std::vector<uint8_t> mask(static_cast<size_t>(largest + 1), 0);
  for (int64_t b : beams)
    if (b >= 0) mask[static_cast<size_t>(b)] = 1;
  return mask;
}

// Whether ring `r` is in the mask (rings outside it, -1 included, are not).
inline bool in_beam_mask(const std::vector<uint8_t>& mask, int64_t r) {
  return r >= 0 && r < static_cast<int64_t>(mask.size()) && mask[static_cast<size_t>(r)];
}

}  // namespace detail
}  // namespace limoe::corrupt

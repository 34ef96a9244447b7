// Severity/benchmark names, context presets and the common gather step of all corruptions.
#include "limoe/corrupt/corruption.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <stdexcept>

#include "limoe/data/ring_recovery.h"

namespace limoe::corrupt {
namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string scan_name(const data::Scan& scan) { return scan.source.empty() ? std::string("<scan>") : scan.source; }

}  // namespace

std::string severity_name(Severity severity) {
  switch (severity) {
    case Severity::kLight: return "light";
    case Severity::kModerate: return "moderate";
    case Severity::kHeavy: return "heavy";
  }
  throw std::invalid_argument("severity_name: invalid severity value");
}

Severity parse_severity(const std::string& text) {
  const std::string s = lower(text);
  if (s == "light" || s == "1") return Severity::kLight;
  if (s == "moderate" || s == "2") return Severity::kModerate;
  if (s == "heavy" || s == "3") return Severity::kHeavy;
  throw std::invalid_argument("severity '" + text + "' is not one of light, moderate, heavy");
}

std::vector<Severity> all_severities() { return {Severity::kLight, Severity::kModerate, Severity::kHeavy}; }

std::string benchmark_name(Benchmark benchmark) {
  return benchmark == Benchmark::kSemanticKittiC ? "semantickitti-c" : "nuscenes-c";
}

Benchmark parse_benchmark(const std::string& text) {
  const std::string s = lower(text);
  if (s == "semantickitti" || s == "semantickitti-c" || s == "kitti") return Benchmark::kSemanticKittiC;
  if (s == "nuscenes" || s == "nuscenes-c") return Benchmark::kNuScenesC;
  throw std::invalid_argument("benchmark '" + text + "' is not one of semantickitti-c, nuscenes-c");
}

namespace {

CorruptionContext sensor_context(Benchmark benchmark, std::shared_ptr<const data::LabelMap> labels, int64_t rings,
                                 double intensity_full_scale) {
  CorruptionContext c;
  c.benchmark = benchmark;
  c.label_map = std::move(labels);
  c.num_rings = rings;
  c.intensity_full_scale = intensity_full_scale;
  return c;
}

}  // namespace

// HDL-64E, intensity in [0, 1].
CorruptionContext CorruptionContext::semantickitti(std::shared_ptr<const data::LabelMap> labels) {
  return sensor_context(Benchmark::kSemanticKittiC, std::move(labels), 64, 1.0);
}

// HDL-32E, intensity in [0, 255].
CorruptionContext CorruptionContext::nuscenes(std::shared_ptr<const data::LabelMap> labels) {
  return sensor_context(Benchmark::kNuScenesC, std::move(labels), 32, 255.0);
}

namespace detail {

std::vector<float> points_buffer(const data::Scan& scan, const char* corruption) {
  if (!scan.points.defined() || scan.points.dim() != 2 || scan.points.size(1) != 4)
    throw std::invalid_argument(std::string(corruption) + ": " + scan_name(scan) + ": points must be [N, 4]");
  if (scan.points.scalar_type() != at::kFloat)
    throw std::invalid_argument(std::string(corruption) + ": " + scan_name(scan) + ": points must be float32");
  const at::Tensor p = scan.points.contiguous();
  std::vector<float> out(static_cast<size_t>(p.numel()));
  if (!out.empty()) std::memcpy(out.data(), p.data_ptr<float>(), out.size() * sizeof(float));
  return out;
}

std::vector<int64_t> rings_of(const data::Scan& scan, const CorruptionContext& context) {
  const int64_t n = scan.num_points();
  at::Tensor ring;
  if (scan.has_ring()) {
    if (scan.ring.dim() != 1 || scan.ring.size(0) != n)
      throw std::invalid_argument(scan_name(scan) + ": ring count " + std::to_string(scan.ring.numel()) +
                                  " != point count " + std::to_string(n));
    ring = scan.ring.to(at::kLong).contiguous();
  } else if (n == 0) {
    return {};
  } else {
    ring = data::recover_rings(scan.points, context.num_rings);
  }
  const int64_t* r = ring.data_ptr<int64_t>();
  return std::vector<int64_t>(r, r + n);
}

std::vector<int64_t> labels_of(const data::Scan& scan, bool required, const char* corruption) {
  if (!scan.has_labels()) {
    if (required)
      throw std::invalid_argument(std::string(corruption) + ": " + scan_name(scan) +
                                  ": this corruption selects points by semantic class and needs labels");
    return {};
  }
  const int64_t n = scan.num_points();
  if (scan.labels.dim() != 1 || scan.labels.size(0) != n)
    throw std::invalid_argument(std::string(corruption) + ": " + scan_name(scan) + ": label count " +
                                std::to_string(scan.labels.numel()) + " != point count " + std::to_string(n));
  const at::Tensor l = scan.labels.to(at::kLong).contiguous();
  const int64_t* p = l.data_ptr<int64_t>();
  return std::vector<int64_t>(p, p + n);
}

int64_t ignore_index(const CorruptionContext& context, const char* corruption) {
  if (!context.label_map)
    throw std::invalid_argument(std::string(corruption) +
                                ": the corruption context has no label map (needed for labelled scans)");
  return context.label_map->ignore_index();
}

TrackedScan assemble(const data::Scan& input, std::vector<float> points, std::vector<int64_t> source,
                     std::vector<uint8_t> moved, const CorruptionContext& context, const char* corruption,
                     const std::vector<int64_t>* rings) {
  const int64_t m = static_cast<int64_t>(source.size());
  if (points.size() != source.size() * 4 || moved.size() != source.size())
    throw std::logic_error(std::string(corruption) + ": internal size mismatch while assembling the scan");
  TrackedScan out;
  out.scan.cameras = input.cameras;
  out.scan.ego_pose = input.ego_pose;
  out.scan.source = input.source;
  out.scan.id = input.id;
  out.scan.points = at::empty({m, 4}, at::kFloat);
  if (m > 0) std::memcpy(out.scan.points.data_ptr<float>(), points.data(), points.size() * sizeof(float));
  out.source = at::empty({m}, at::kLong);
  int64_t* src = out.source.data_ptr<int64_t>();
  std::copy(source.begin(), source.end(), src);
  out.moved = at::empty({m}, at::kBool);
  bool* mv = out.moved.data_ptr<bool>();
  for (int64_t i = 0; i < m; ++i) mv[i] = moved[static_cast<size_t>(i)] != 0;

  if (input.has_labels()) {
    const bool any_moved = std::any_of(moved.begin(), moved.end(), [](uint8_t v) { return v != 0; });
    const int64_t ignore = any_moved ? ignore_index(context, corruption) : -1;
    const std::vector<int64_t> in = labels_of(input, true, corruption);
    out.scan.labels = at::empty({m}, at::kLong);
    int64_t* l = out.scan.labels.data_ptr<int64_t>();
    for (int64_t i = 0; i < m; ++i) l[i] = mv[i] ? ignore : in[static_cast<size_t>(src[i])];
  }
  if (rings != nullptr || input.has_ring()) {
    std::vector<int64_t> local;
    if (rings == nullptr) {
      local = rings_of(input, context);
      rings = &local;
    }
    out.scan.ring = at::empty({m}, at::kLong);
    int64_t* r = out.scan.ring.data_ptr<int64_t>();
    for (int64_t i = 0; i < m; ++i) r[i] = (*rings)[static_cast<size_t>(src[i])];
  }
  return out;
}

}  // namespace detail
}  // namespace limoe::corrupt

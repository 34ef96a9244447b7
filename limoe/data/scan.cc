// collate() and validate_scan(): batching scans and rejecting inconsistent ones early.
#include "limoe/data/scan.h"

#include <ATen/ATen.h>

#include <sstream>
#include <stdexcept>

namespace limoe::data {
namespace {

[[noreturn]] void fail(const Scan& scan, const std::string& what) {
  throw std::runtime_error((scan.source.empty() ? std::string("<scan>") : scan.source) + ": " + what);
}

}  // namespace

void validate_scan(const Scan& scan, int64_t num_classes) {
  if (!scan.points.defined()) fail(scan, "scan has no points tensor");
  // 5 columns: the multi-sweep input's time lag (multi_sweep_scan.h).
  if (scan.points.dim() != 2 || (scan.points.size(1) != 4 && scan.points.size(1) != 5))
    fail(scan, "points must be [N, 4] (or [N, 5] with a time-lag column), got " + std::string(c10::str(scan.points.sizes())));
  if (scan.points.scalar_type() != at::kFloat) fail(scan, "points must be float32");
  const int64_t n = scan.points.size(0);
  if (n > 0 && !at::isfinite(scan.points).all().item<bool>()) {
    const int64_t bad = (~at::isfinite(scan.points).all(1)).nonzero().select(1, 0)[0].item<int64_t>();
    fail(scan, "point " + std::to_string(bad) + " has a NaN or infinite value");
  }
  if (scan.labels.defined()) {
    if (scan.labels.dim() != 1 || scan.labels.size(0) != n)
      fail(scan, "label count " + std::to_string(scan.labels.numel()) + " != point count " +
                     std::to_string(n));
    if (scan.labels.scalar_type() != at::kLong) fail(scan, "labels must be int64");
    if (n > 0 && num_classes > 0) {
      const int64_t lo = scan.labels.min().item<int64_t>();
      const int64_t hi = scan.labels.max().item<int64_t>();
      if (lo < 0 || hi > num_classes)
        fail(scan, "label ids must be in [0, " + std::to_string(num_classes) + "] (ignore = " +
                       std::to_string(num_classes) + "), got range [" + std::to_string(lo) + ", " +
                       std::to_string(hi) + "]");
    }
  }
  if (scan.ring.defined() && (scan.ring.dim() != 1 || scan.ring.size(0) != n))
    fail(scan, "ring count " + std::to_string(scan.ring.numel()) + " != point count " + std::to_string(n));
}

Batch collate(std::vector<Scan> scans) {
  Batch batch;
  batch.offsets.reserve(scans.size() + 1);
  batch.offsets.push_back(0);
  std::vector<at::Tensor> points, index, labels, rings;
  bool all_labels = !scans.empty(), all_rings = !scans.empty();
  for (size_t b = 0; b < scans.size(); ++b) {
    const Scan& s = scans[b];
    const int64_t n = s.num_points();
    points.push_back(s.points.defined() ? s.points : at::zeros({0, 4}, at::kFloat));
    index.push_back(at::full({n}, static_cast<int64_t>(b), at::kLong));
    all_labels = all_labels && s.has_labels();
    all_rings = all_rings && s.has_ring();
    if (s.has_labels()) labels.push_back(s.labels);
    if (s.has_ring()) rings.push_back(s.ring.to(at::kLong));
    batch.offsets.push_back(batch.offsets.back() + n);
  }
  if (scans.empty()) {
    batch.points = at::zeros({0, 4}, at::kFloat);
    batch.batch_index = at::zeros({0}, at::kLong);
  } else {
    batch.points = at::cat(points, 0);
    batch.batch_index = at::cat(index, 0);
    if (all_labels) batch.labels = at::cat(labels, 0);
    if (all_rings) batch.ring = at::cat(rings, 0);
  }
  batch.scans = std::move(scans);
  return batch;
}

}  // namespace limoe::data

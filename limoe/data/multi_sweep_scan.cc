// with_earlier_sweeps: Dataset::get + Dataset::sweeps -> one [M, 5] scan, sweep points ignored.
#include "limoe/data/multi_sweep_scan.h"

#include <ATen/ATen.h>

#include <stdexcept>

namespace limoe::data {

SweepScan with_earlier_sweeps(const Dataset& ds, size_t row, int64_t sweeps, int64_t ignore_label) {
  if (sweeps < 1) throw std::invalid_argument("with_earlier_sweeps: sweeps must be >= 1, got " + std::to_string(sweeps));
  SweepScan out;
  out.scan = ds.get(row);
  const MultiSweep m = ds.sweeps(row, sweeps);
  const int64_t key = out.scan.num_points();
  if (m.key_points != key)
    throw std::runtime_error(out.scan.source + ": the multi-sweep cloud's key frame has " + std::to_string(m.key_points) +
                             " points, the scan " + std::to_string(key));
  out.key_points = key;
  out.sweeps_used = m.sweeps_used;
  out.scan.points = at::cat({m.points, m.time_lag.to(at::kFloat).unsqueeze(1)}, 1).contiguous();
  if (out.scan.labels.defined()) {
    const int64_t extra = m.points.size(0) - key;
    out.scan.labels = at::cat({out.scan.labels.to(at::kLong), at::full({extra}, ignore_label, at::kLong)});
  }
  out.scan.ring = at::Tensor();
  return out;
}

}  // namespace limoe::data

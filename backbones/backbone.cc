// BackboneInput helpers and parameter counting.
#include "backbones/backbone.h"

#include <ATen/ATen.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "limoe/data/scan.h"

namespace limoe::backbones {

BackboneInput BackboneInput::from_batch(const limoe::data::Batch& batch) {
  if (batch.points.defined() && batch.points.size(0) == 0 && !batch.scans.empty()) {
    // Named here, where the scans' files are still known (the nets see only tensors).
    std::string files;
    for (size_t i = 0; i < batch.scans.size() && i < 4; ++i) files += (i ? ", " : "") + batch.scans[i].source;
    if (batch.scans.size() > 4) files += ", ...";
    throw std::runtime_error(files + ": " + (batch.scans.size() == 1 ? "the scan is empty" : "every scan of the batch is empty") +
                             " (0 points); a net needs at least one point per batch");
  }
  BackboneInput in;
  in.points = batch.points;
  in.batch_index = batch.batch_index;
  in.batch_size = batch.size();
  return in;
}

int64_t BackboneInput::validate() const {
  TORCH_CHECK(points.defined() && points.dim() == 2 && points.size(1) >= 4 &&
                  points.scalar_type() == at::kFloat,
              "BackboneInput.points: expected [P, 4] float32, got ",
              points.defined() ? points.sizes() : at::IntArrayRef{}, " ",
              points.defined() ? points.scalar_type() : at::kFloat);
  TORCH_CHECK(points.size(0) > 0, "BackboneInput.points: the batch has no points");
  TORCH_CHECK(batch_index.defined() && batch_index.dim() == 1 &&
                  batch_index.size(0) == points.size(0) && batch_index.scalar_type() == at::kLong,
              "BackboneInput.batch_index: expected [", points.size(0), "] int64");
  const int64_t lo = batch_index.min().item<int64_t>();
  const int64_t hi = batch_index.max().item<int64_t>();
  const int64_t b = batch_size > 0 ? batch_size : hi + 1;
  TORCH_CHECK(lo >= 0 && hi < b, "BackboneInput.batch_index: values must lie in [0, ", b,
              "), got [", lo, ", ", hi, "]");
  TORCH_CHECK(at::isfinite(points).all().item<bool>(), "BackboneInput.points: NaN or Inf values");
  return b;
}

int64_t count_parameters(const torch::nn::Module& module) {
  int64_t n = 0;
  for (const auto& p : module.parameters(/*recurse=*/true)) n += p.numel();
  return n;
}

int64_t scale_width(int64_t channels, double width) {
  return std::max<int64_t>(1, std::llround(static_cast<double>(channels) * width));
}

}  // namespace limoe::backbones

// Class-mask superpixels and the per-scan id spaces of the view-consistency alignment.
#include "stages/pretrain/view_consistent_superpixels.h"

#include <ATen/ATen.h>

#include <stdexcept>

namespace limoe::stages {

at::Tensor class_superpixels(const at::Tensor& class_mask, int64_t num_classes, const std::string& source) {
  if (!class_mask.defined())
    throw std::runtime_error(source + ": view-consistent superpixels (superpixels: class_mask) need a class mask "
                             "for every camera (<image>.mask.png); this camera has none");
  if (class_mask.dim() != 2 || class_mask.scalar_type() != at::kLong)
    throw std::runtime_error(source + ": class mask must be [h, w] int64");
  if (class_mask.numel() > 0 && (class_mask.min().item<int64_t>() < 0 || class_mask.max().item<int64_t>() > num_classes))
    throw std::runtime_error(source + ": class mask ids must lie in [0, " + std::to_string(num_classes) + "]");
  return class_mask.contiguous();
}

std::vector<int64_t> view_consistent_offsets(const std::vector<int64_t>& views_per_scan, int64_t ids_per_scan) {
  if (ids_per_scan < 1) throw std::invalid_argument("view_consistent_offsets: ids_per_scan must be >= 1");
  std::vector<int64_t> out;
  for (size_t b = 0; b < views_per_scan.size(); ++b)
    for (int64_t v = 0; v < views_per_scan[b]; ++v) out.push_back(static_cast<int64_t>(b) * ids_per_scan);
  return out;
}

}  // namespace limoe::stages

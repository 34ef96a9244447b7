// majority_labels, first_point_labels and range_image_labels.
#include "stages/sms/projected_labels.h"

#include <ATen/ATen.h>

namespace limoe::stages {

at::Tensor majority_labels(const at::Tensor& labels, const at::Tensor& groups, int64_t num_groups, int64_t num_classes) {
  TORCH_CHECK(labels.dim() == 1 && labels.scalar_type() == at::kLong, "majority_labels: labels must be [P] int64");
  TORCH_CHECK(groups.dim() == 1 && groups.scalar_type() == at::kLong && groups.size(0) == labels.size(0),
              "majority_labels: groups must be [", labels.size(0), "] int64, got ", groups.sizes());
  TORCH_CHECK(num_groups >= 0 && num_classes > 0, "majority_labels: bad sizes");
  if (labels.numel() > 0) {
    TORCH_CHECK(groups.min().item<int64_t>() >= 0 && groups.max().item<int64_t>() < num_groups,
                "majority_labels: groups outside [0, ", num_groups, ")");
    TORCH_CHECK(labels.min().item<int64_t>() >= 0 && labels.max().item<int64_t>() <= num_classes,
                "majority_labels: labels outside [0, ", num_classes, "]");
  }
  const at::Tensor keep = labels < num_classes;
  const at::Tensor g = groups.masked_select(keep), l = labels.masked_select(keep);
  at::Tensor votes = at::zeros({num_groups * num_classes}, at::kLong);
  votes.index_add_(0, g * num_classes + l, at::ones_like(l));
  votes = votes.view({num_groups, num_classes});
  // score = votes * (C + 1) + (C - 1 - c): the largest vote wins, then the lowest class id; exact in int64.
  const at::Tensor tie = at::arange(num_classes - 1, -1, -1, at::kLong);
  const at::Tensor best = (votes * (num_classes + 1) + tie).argmax(1);
  return at::where(votes.sum(1) > 0, best, at::full_like(best, num_classes));
}

at::Tensor first_point_labels(const at::Tensor& labels, const at::Tensor& groups, int64_t num_groups, int64_t num_classes) {
  TORCH_CHECK(labels.dim() == 1 && labels.scalar_type() == at::kLong, "first_point_labels: labels must be [P] int64");
  TORCH_CHECK(groups.dim() == 1 && groups.scalar_type() == at::kLong && groups.size(0) == labels.size(0),
              "first_point_labels: groups must be [", labels.size(0), "] int64, got ", groups.sizes());
  TORCH_CHECK(num_groups >= 0 && num_classes > 0, "first_point_labels: bad sizes");
  const int64_t p = labels.size(0);
  if (p == 0) return at::full({num_groups}, num_classes, at::kLong);
  TORCH_CHECK(groups.min().item<int64_t>() >= 0 && groups.max().item<int64_t>() < num_groups,
              "first_point_labels: groups outside [0, ", num_groups, ")");
  TORCH_CHECK(labels.min().item<int64_t>() >= 0 && labels.max().item<int64_t>() <= num_classes,
              "first_point_labels: labels outside [0, ", num_classes, "]");
  at::Tensor first = at::full({num_groups}, p, at::kLong);  // p = "no point"
  first.scatter_reduce_(0, groups, at::arange(p, at::kLong), "amin", true);
  const at::Tensor has = first < p;
  return at::where(has, labels.index_select(0, first.clamp_max(p - 1)), at::full_like(first, num_classes));
}

at::Tensor range_image_labels(const at::Tensor& labels, const at::Tensor& batch_index, const at::Tensor& rows,
                              const at::Tensor& cols, int64_t batch_size, int64_t height, int64_t width,
                              int64_t num_classes) {
  TORCH_CHECK(rows.sizes() == labels.sizes() && cols.sizes() == labels.sizes() && batch_index.sizes() == labels.sizes(),
              "range_image_labels: labels, batch_index, rows and cols must all be [P]");
  const at::Tensor pixel = (batch_index * height + rows) * width + cols;
  return majority_labels(labels, pixel, batch_size * height * width, num_classes).view({batch_size, height, width});
}

}  // namespace limoe::stages

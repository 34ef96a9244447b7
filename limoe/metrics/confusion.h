// Confusion matrix, per-class IoU, mIoU, accuracy, per-class accuracy and mAcc for semantic segmentation (ignore excluded).
// Not for: robustness aggregation (mCE/mRR live in limoe/metrics/robustness.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::metrics {

// Accumulates counts[target][pred] over many scans; the ignore index (== num_classes) is skipped.
class ConfusionMatrix {
 public:
  explicit ConfusionMatrix(int64_t num_classes);

  // pred, target: [N] int64 train ids. Targets equal to the ignore index are skipped; any other
  // value outside [0, num_classes) in either tensor throws naming the tensor and the value.
  void update(const at::Tensor& pred, const at::Tensor& target);
  // Adds another matrix's counts (e.g. from another rank or another scan folder).
  void merge(const ConfusionMatrix& other);
  void reset();

  int64_t num_classes() const { return num_classes_; }
  int64_t ignore_index() const { return num_classes_; }
  // counts()[t * C + p]: points of target class t predicted as p.
  const std::vector<int64_t>& counts() const { return counts_; }
  int64_t count(int64_t target, int64_t pred) const { return counts_[target * num_classes_ + pred]; }
  int64_t total() const;

  // TP / (TP + FP + FN) per class; NaN for a class that never occurs in target nor prediction.
  std::vector<double> iou() const;
  // Mean of iou() over the classes where it is defined (NaN-mean, as the reference evaluators).
  double miou() const;
  // Correct / all non-ignored points (0 when there are none).
  double accuracy() const;
  // Per-class accuracy (recall) TP / (TP + FN) = TP / ground-truth points of the class; NaN for a
  // class with no ground-truth point (its accuracy is undefined, unlike its IoU when predicted).
  std::vector<double> class_accuracy() const;
  // mAcc: mean of class_accuracy() over the classes where it is defined (0 when none is).
  double macc() const;

 private:
  int64_t num_classes_;
  std::vector<int64_t> counts_;
};

}  // namespace limoe::metrics

// ConfusionMatrix: counts via a single bincount over target * C + pred.
#include "limoe/metrics/confusion.h"

#include <ATen/ATen.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace limoe::metrics {
namespace {

// Mean over the defined (non-NaN) values, as the reference evaluators' NaN-means; 0 when none is.
double defined_mean(const std::vector<double>& values) {
  double sum = 0;
  int64_t n = 0;
  for (double v : values) {
    if (std::isnan(v)) continue;
    sum += v;
    ++n;
  }
  return n == 0 ? 0.0 : sum / static_cast<double>(n);
}

}  // namespace

ConfusionMatrix::ConfusionMatrix(int64_t num_classes)
    : num_classes_(num_classes), counts_(static_cast<size_t>(num_classes * num_classes), 0) {
  if (num_classes <= 0) throw std::invalid_argument("ConfusionMatrix: num_classes must be > 0");
}

void ConfusionMatrix::update(const at::Tensor& pred, const at::Tensor& target) {
  if (pred.dim() != 1 || target.dim() != 1 || pred.size(0) != target.size(0))
    throw std::invalid_argument("ConfusionMatrix::update: pred and target must be [N] of equal N, got " +
                                std::string(c10::str(pred.sizes())) + " and " +
                                std::string(c10::str(target.sizes())));
  if (pred.numel() == 0) return;
  at::Tensor p = pred.to(at::kLong).contiguous();
  at::Tensor t = target.to(at::kLong).contiguous();
  at::Tensor keep = t.ne(num_classes_);
  p = p.masked_select(keep);
  t = t.masked_select(keep);
  if (t.numel() == 0) return;
  auto check_range = [this](const at::Tensor& x, const char* name) {
    const int64_t lo = x.min().item<int64_t>(), hi = x.max().item<int64_t>();
    if (lo < 0 || hi >= num_classes_)
      throw std::out_of_range(std::string("ConfusionMatrix::update: ") + name + " holds class id " +
                              std::to_string(lo < 0 ? lo : hi) + " outside [0, " +
                              std::to_string(num_classes_) + ")");
  };
  check_range(t, "target");
  check_range(p, "pred");
  at::Tensor bins = at::bincount(t * num_classes_ + p, {}, num_classes_ * num_classes_);
  const int64_t* b = bins.data_ptr<int64_t>();
  for (size_t i = 0; i < counts_.size(); ++i) counts_[i] += b[i];
}

void ConfusionMatrix::merge(const ConfusionMatrix& other) {
  if (other.num_classes_ != num_classes_)
    throw std::invalid_argument("ConfusionMatrix::merge: class counts differ (" +
                                std::to_string(num_classes_) + " vs " +
                                std::to_string(other.num_classes_) + ")");
  for (size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
}

void ConfusionMatrix::reset() { std::fill(counts_.begin(), counts_.end(), 0); }

int64_t ConfusionMatrix::total() const {
  int64_t s = 0;
  for (int64_t c : counts_) s += c;
  return s;
}

std::vector<double> ConfusionMatrix::iou() const {
  std::vector<double> out(static_cast<size_t>(num_classes_));
  for (int64_t c = 0; c < num_classes_; ++c) {
    int64_t tp = count(c, c), fp = 0, fn = 0;
    for (int64_t o = 0; o < num_classes_; ++o) {
      if (o == c) continue;
      fn += count(c, o);
      fp += count(o, c);
    }
    const int64_t denom = tp + fp + fn;
    out[c] = denom == 0 ? std::numeric_limits<double>::quiet_NaN()
                        : static_cast<double>(tp) / static_cast<double>(denom);
  }
  return out;
}

double ConfusionMatrix::miou() const { return defined_mean(iou()); }

double ConfusionMatrix::accuracy() const {
  int64_t correct = 0;
  for (int64_t c = 0; c < num_classes_; ++c) correct += count(c, c);
  const int64_t all = total();
  return all == 0 ? 0.0 : static_cast<double>(correct) / static_cast<double>(all);
}

std::vector<double> ConfusionMatrix::class_accuracy() const {
  std::vector<double> out(static_cast<size_t>(num_classes_));
  for (int64_t c = 0; c < num_classes_; ++c) {
    int64_t points = 0;
    for (int64_t p = 0; p < num_classes_; ++p) points += count(c, p);
    out[c] = points == 0 ? std::numeric_limits<double>::quiet_NaN()
                         : static_cast<double>(count(c, c)) / static_cast<double>(points);
  }
  return out;
}

double ConfusionMatrix::macc() const { return defined_mean(class_accuracy()); }

}  // namespace limoe::metrics

// What the evaluations share: the JSON of a confusion matrix's metrics, the scan loop of the
// training-time evaluations (probe / finetune, SMS), the eval.json / eval.jsonl records they write
// and the hook that decides when they run.
// Not for: the metric formulas (limoe/metrics/confusion.h) or the checkpoint runner (evaluate.h).
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "limoe/data/scan.h"
#include "limoe/metrics/confusion.h"
#include "stages/common/dataset_config.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {

// {class name: IoU in percent | null (the class is in neither targets nor predictions)}; a class
// past the end of `class_names` is named by its id.
nlohmann::json iou_by_class(const metrics::ConfusionMatrix& cm, const std::vector<std::string>& class_names);

// {"miou", "accuracy", "macc" (mean per-class accuracy; percent), "iou": iou_by_class}.
nlohmann::json confusion_summary(const metrics::ConfusionMatrix& cm, const std::vector<std::string>& class_names);

// Calls `per_scan` on each of the first `max_scans` scans of `source` (0 = all), cameras dropped
// (the nets read points only), with `model` in eval mode under no-grad (its mode is restored after).
void for_each_scan_in_eval_mode(torch::nn::Module& model, const DataSource& source, int64_t max_scans,
                                const std::function<void(const data::Scan&)>& per_scan);

// The same with every scan collated alone; throws naming the scan file when a scan has no labels.
void for_each_eval_scan(torch::nn::Module& model, const DataSource& source, int64_t max_scans,
                        const std::function<void(const data::Batch&)>& per_scan);

// True after an epoch that ends a multiple of `every` epochs (0 = never), except the last step
// (the end-of-training evaluation covers it).
bool eval_due_after_epoch(const Trainer& t, int64_t every);

// `metrics` with "step", "epoch", "when" and "mode" added, written to <work_dir>/eval.json (the
// last evaluation) and appended to <work_dir>/eval.jsonl (all of them), both atomically.
nlohmann::json write_eval_record(const Trainer& t, nlohmann::json metrics, const std::string& when,
                                 const std::string& mode);

// The training-time validation of a stage with data.val (probe / finetune, SMS): evaluates after
// every `eval_every`-th epoch (eval_due_after_epoch) and at the end, on the lead rank only, at
// most once per step, and keeps the last record (null until one ran) for the best-checkpoint hook.
class ValidationHook : public Hook {
 public:
  // has_val_data: the stage has data.val (else the hook never evaluates); eval_every: its
  // eval_every setting (0 = only at the end).
  ValidationHook(bool has_val_data, int64_t eval_every) : has_val_data_(has_val_data), eval_every_(eval_every) {}
  void after_epoch(Trainer& t) override;
  void after_train(Trainer& t) override;
  const nlohmann::json& last() const { return last_; }

 protected:
  // One evaluation (`when`: "epoch" or "end"): writes its record, logs it and returns it; nullopt
  // when there was nothing to evaluate (last() keeps the previous record).
  virtual std::optional<nlohmann::json> evaluate(Trainer& t, const std::string& when) = 0;

 private:
  void run(Trainer& t, const std::string& when);
  const bool has_val_data_;
  const int64_t eval_every_;
  nlohmann::json last_;
  int64_t last_step_ = -1;
};

// The ValidationHook of a task that has val_data() and config().eval_every: each evaluation is
// `evaluate_on_val(task, trainer, when)`, declared beside the task (found by argument lookup).
template <typename TaskT>
class TaskValidationHook : public ValidationHook {
 public:
  explicit TaskValidationHook(TaskT& task)
      : ValidationHook(task.val_data() != nullptr, task.config().eval_every), task_(task) {}

 private:
  std::optional<nlohmann::json> evaluate(Trainer& t, const std::string& when) override {
    return evaluate_on_val(task_, t, when);
  }
  TaskT& task_;
};

}  // namespace limoe::stages

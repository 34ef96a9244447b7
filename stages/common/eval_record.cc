// Confusion-matrix JSON, the training-time evaluation loop and the eval.json / eval.jsonl records.
#include "stages/common/eval_record.h"

#include <utility>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::stages {

nlohmann::json iou_by_class(const metrics::ConfusionMatrix& cm, const std::vector<std::string>& class_names) {
  const auto iou = cm.iou();
  nlohmann::json per = nlohmann::json::object();
  for (size_t c = 0; c < iou.size(); ++c) {
    const std::string name = c < class_names.size() ? class_names[c] : std::to_string(c);
    per[name] = std::isnan(iou[c]) ? nlohmann::json(nullptr) : nlohmann::json(100.0 * iou[c]);
  }
  return per;
}

nlohmann::json confusion_summary(const metrics::ConfusionMatrix& cm, const std::vector<std::string>& class_names) {
  nlohmann::json j;
  j["miou"] = 100.0 * cm.miou();
  j["accuracy"] = 100.0 * cm.accuracy();
  j["macc"] = 100.0 * cm.macc();
  j["iou"] = iou_by_class(cm, class_names);
  return j;
}

void for_each_scan_in_eval_mode(torch::nn::Module& model, const DataSource& source, int64_t max_scans,
                                const std::function<void(const data::Scan&)>& per_scan) {
  torch::NoGradGuard no_grad;
  const bool was_training = model.is_training();
  model.eval();
  const int64_t n = max_scans > 0 ? std::min(max_scans, source.size()) : source.size();
  for (int64_t i = 0; i < n; ++i) {
    data::Scan scan = source.get(i);
    scan.cameras.clear();
    per_scan(scan);
  }
  if (was_training) model.train();
}

void for_each_eval_scan(torch::nn::Module& model, const DataSource& source, int64_t max_scans,
                        const std::function<void(const data::Batch&)>& per_scan) {
  for_each_scan_in_eval_mode(model, source, max_scans, [&](const data::Scan& scan) {
    if (!scan.has_labels()) throw std::runtime_error(scan.source + ": evaluation needs point labels");
    per_scan(data::collate({scan}));
  });
}

bool eval_due_after_epoch(const Trainer& t, int64_t every) {
  if (every <= 0 || t.steps_per_epoch() <= 0) return false;
  const int64_t epochs_done = t.step() / t.steps_per_epoch();
  return epochs_done > 0 && epochs_done % every == 0 && t.step() < t.total_steps();
}

nlohmann::json write_eval_record(const Trainer& t, nlohmann::json j, const std::string& when,
                                 const std::string& mode) {
  j["step"] = t.step();
  j["epoch"] = t.step() / std::max<int64_t>(t.steps_per_epoch(), 1);
  j["when"] = when;
  j["mode"] = mode;
  namespace fs = std::filesystem;
  const std::string dir = t.options().work_dir;
  io::write_text_atomically((fs::path(dir) / "eval.json").string(), j.dump(2) + "\n");
  std::string lines;
  const fs::path jsonl = fs::path(dir) / "eval.jsonl";
  if (fs::exists(jsonl)) lines = io::read_file(jsonl.string());
  lines += j.dump() + "\n";
  io::write_text_atomically(jsonl.string(), lines);
  return j;
}

void ValidationHook::run(Trainer& t, const std::string& when) {
  if (!t.is_lead() || !has_val_data_ || t.step() == last_step_) return;
  last_step_ = t.step();
  if (auto record = evaluate(t, when)) last_ = std::move(*record);
}

void ValidationHook::after_epoch(Trainer& t) {
  if (eval_due_after_epoch(t, eval_every_)) run(t, "epoch");
}

void ValidationHook::after_train(Trainer& t) { run(t, "end"); }

}  // namespace limoe::stages

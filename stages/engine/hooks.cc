// The built-in hooks: checkpoints, metrics log, progress.
#include "stages/engine/hooks.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "limoe/io/progress.h"
#include "stages/engine/checkpoint_files.h"
#include "stages/engine/metrics_log.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {
namespace fs = std::filesystem;

// ---------------------------------------------------------------- checkpoints

CheckpointHook::CheckpointHook(int64_t every, bool at_end, int keep_last)
    : every_(every), at_end_(at_end), keep_last_(keep_last) {}

void CheckpointHook::after_step(Trainer& t, const StepResult& r) {
  if (every_ > 0 && r.step % every_ == 0) save(t);
}

void CheckpointHook::after_train(Trainer& t) {
  if (at_end_ && last_saved_ != t.step() && t.step() > t.start_step()) save(t);
}

void CheckpointHook::on_interrupt(Trainer& t) {
  if (last_saved_ != t.step() && t.step() > t.start_step()) save(t);
}

void CheckpointHook::save(Trainer& t) {
  const fs::path dir = t.checkpoint_dir();
  const std::string name = checkpoint_step_file_name(t.step());
  try {
    t.save_checkpoint((dir / name).string());  // collective
  } catch (const std::exception& e) {
    // The atomic writer left every earlier file as it was: say which checkpoint still stands.
    std::error_code ec;
    const fs::path last = dir / "last.ckpt";
    const std::string kept = fs::exists(last, ec) ? std::string("last.ckpt") : std::string("none was saved before");
    throw std::runtime_error("checkpoint of step " + std::to_string(t.step()) + " not saved: " + e.what() +
                             "; the previous checkpoint is intact (" + kept + ")");
  }
  last_saved_ = t.step();
  if (!t.is_lead()) return;
  publish_checkpoint_file(dir / name, dir / "last.ckpt");
  if (keep_last_ <= 0) return;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    const auto fname = e.path().filename().string();
    if (fname.rfind("step_", 0) == 0 && e.path().extension() == ".ckpt") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());  // zero-padded step numbers sort by step
  for (size_t i = 0; i + static_cast<size_t>(keep_last_) < files.size(); ++i) {
    if (files[i].filename() == name) continue;
    std::error_code ec;
    fs::remove(files[i], ec);
  }
}

// ---------------------------------------------------------------- metrics log

MetricsLogHook::MetricsLogHook(int64_t every) : every_(std::max<int64_t>(every, 1)) {}
MetricsLogHook::~MetricsLogHook() = default;

void MetricsLogHook::before_train(Trainer& t) {
  if (!t.is_lead()) return;
  const int64_t resume_step = t.start_step() > 0 ? t.start_step() : -1;
  log_ = std::make_unique<MetricsLog>((fs::path(t.options().work_dir) / "metrics.jsonl").string(), resume_step);
  interval_start_ = t.elapsed_seconds();
}

void MetricsLogHook::on_interrupt(Trainer& t) {
  if (log_ && count_ > 0) flush(t, last_);
}

void MetricsLogHook::after_step(Trainer& t, const StepResult& r) {
  if (!log_) return;
  last_ = r;
  for (const auto& [k, v] : r.losses) loss_sum_[k] += v;
  ++count_;
  samples_ += r.samples;
  data_time_ += r.data_time;
  compute_time_ += r.compute_time;
  if (r.step % every_ == 0 || r.step == t.total_steps()) flush(t, r);
}

void MetricsLogHook::flush(Trainer& t, const StepResult& r) {
  const double now = t.elapsed_seconds();
  const double span = std::max(now - interval_start_, 1e-9);
  nlohmann::ordered_json rec;
  rec["step"] = r.step;
  rec["epoch"] = r.epoch;
  rec["lr"] = r.lrs.empty() ? 0.0 : r.lrs.front();
  if (r.lrs.size() > 1) rec["lrs"] = r.lrs;
  nlohmann::ordered_json losses = nlohmann::ordered_json::object();
  for (const auto& [k, v] : loss_sum_) losses[k] = v / static_cast<double>(count_);
  rec["losses"] = losses;
  rec["time"] = now;
  rec["throughput"] = static_cast<double>(samples_) / span;
  rec["data_time"] = data_time_ / static_cast<double>(count_);
  rec["compute_time"] = compute_time_ / static_cast<double>(count_);
  if (r.grad_norm >= 0) rec["grad_norm"] = r.grad_norm;
  log_->write(rec);
  loss_sum_.clear();
  count_ = samples_ = 0;
  data_time_ = compute_time_ = 0.0;
  interval_start_ = now;
}

// ---------------------------------------------------------------- progress

ProgressHook::ProgressHook(std::ostream* out, double plain_interval_s) : out_(out), interval_(plain_interval_s) {}
ProgressHook::~ProgressHook() = default;

void ProgressHook::before_train(Trainer& t) {
  if (!t.is_lead()) return;
  start_step_ = t.start_step();
  std::string label = "train";
  if (start_step_ > 0) label += " (from step " + std::to_string(start_step_) + ")";
  progress_ = std::make_unique<io::Progress>(label, t.total_steps() - start_step_, out_, interval_);
}

void ProgressHook::after_step(Trainer& t, const StepResult& r) {
  if (!progress_) return;
  char buf[96];
  auto it = r.losses.find("loss");
  std::snprintf(buf, sizeof buf, "epoch %lld loss %.4f lr %.2e", static_cast<long long>(r.epoch),
                it == r.losses.end() ? 0.0 : it->second, r.lrs.empty() ? 0.0 : r.lrs.front());
  last_extra_ = buf;
  progress_->update(r.step - start_step_, last_extra_);
}

void ProgressHook::after_train(Trainer& t) {
  if (progress_) progress_->finish(last_extra_);
}

}  // namespace limoe::stages

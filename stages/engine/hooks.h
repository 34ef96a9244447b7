// Hook points of the trainer (before/after train, epoch, step) and the built-in hooks: periodic
// checkpoints, the JSONL metrics log, console progress. Not for: the loop itself (trainer.h).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

namespace limoe::io {
class Progress;
}

namespace limoe::stages {

class Trainer;
class MetricsLog;

// What one optimizer step produced (the same on every rank: losses are averaged over ranks).
struct StepResult {
  int64_t step = 0;            // steps done, this one included (1-based)
  int64_t epoch = 0;
  int64_t batch_in_epoch = 0;  // 0-based
  std::vector<double> lrs;     // lr of each optimizer group used for this step
  std::map<std::string, double> losses;  // every entry of the task's loss dict
  double grad_norm = -1.0;     // global gradient norm before clipping (-1 when clipping is off)
  double data_time = 0.0;      // seconds spent waiting for the batch
  double compute_time = 0.0;   // seconds of forward, backward, all-reduce and optimizer step
  int64_t samples = 0;         // items in the global batch (all ranks)
};

// Every hook point is called on every rank; a hook that writes files checks trainer.is_lead().
// A hook that calls a collective (e.g. saving a checkpoint) must do so at the same points on
// every rank.
class Hook {
 public:
  virtual ~Hook() = default;
  virtual void before_train(Trainer&) {}
  virtual void after_train(Trainer&) {}
  virtual void before_epoch(Trainer&) {}
  virtual void after_epoch(Trainer&) {}
  virtual void before_step(Trainer&) {}
  virtual void after_step(Trainer&, const StepResult&) {}
  // The run stops on SIGINT / SIGTERM after a completed step (instead of after_train): keep what
  // must survive (the checkpoint hook saves one, the metrics log flushes its interval).
  virtual void on_interrupt(Trainer&) {}
};

// Saves <work_dir>/checkpoints/step_<8 digits>.ckpt every `every` steps (0: never) and at the
// end, makes <work_dir>/checkpoints/last.ckpt a plain file of the newest (a hard link, else a
// copy; replaced atomically: checkpoint_files.h) and keeps only the `keep_last` newest step files
// (0: all; last.ckpt keeps its bytes when its step file goes).
class CheckpointHook : public Hook {
 public:
  CheckpointHook(int64_t every, bool at_end, int keep_last);
  void after_step(Trainer& t, const StepResult& r) override;
  void after_train(Trainer& t) override;
  void on_interrupt(Trainer& t) override;

 private:
  void save(Trainer& t);
  int64_t every_;
  bool at_end_;
  int keep_last_;
  int64_t last_saved_ = -1;
};

// Writes <work_dir>/metrics.jsonl: every `every` steps (and at the last step) one line with
// step, epoch, lr (first group), lrs (all groups), losses (means over the interval), time (s
// since the run began, resumed runs included), throughput (samples/s over the interval),
// data_time and compute_time (s per step over the interval), grad_norm when clipping.
class MetricsLogHook : public Hook {
 public:
  explicit MetricsLogHook(int64_t every);
  ~MetricsLogHook() override;
  void before_train(Trainer& t) override;
  void after_step(Trainer& t, const StepResult& r) override;
  void on_interrupt(Trainer& t) override;

 private:
  void flush(Trainer& t, const StepResult& r);
  int64_t every_;
  StepResult last_;
  std::unique_ptr<MetricsLog> log_;
  std::map<std::string, double> loss_sum_;
  int64_t count_ = 0, samples_ = 0;
  double data_time_ = 0.0, compute_time_ = 0.0, interval_start_ = 0.0;
};

// A progress bar with rate, ETA and loss on a terminal; plain lines every few seconds otherwise
// (limoe/io/progress.h). Lead rank only.
class ProgressHook : public Hook {
 public:
  explicit ProgressHook(std::ostream* out = nullptr, double plain_interval_s = 5.0);
  ~ProgressHook() override;
  void before_train(Trainer& t) override;
  void after_step(Trainer& t, const StepResult& r) override;
  void after_train(Trainer& t) override;
  void on_interrupt(Trainer& t) override { after_train(t); }

 private:
  std::ostream* out_;
  double interval_;
  int64_t start_step_ = 0;
  std::string last_extra_;
  std::unique_ptr<io::Progress> progress_;
};

}  // namespace limoe::stages

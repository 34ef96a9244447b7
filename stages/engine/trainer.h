// The generic training loop every stage runs on: a Task supplies model, batches and losses; the
// Trainer owns seeding, optimizer and schedule, data loading, gradient all-reduce, hooks,
// checkpoints and resume. Not for: anything stage-specific (losses, heads, datasets).
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "limoe/config/config.h"
#include "stages/engine/checkpoint.h"
#include "stages/engine/data_loader.h"
#include "stages/engine/distributed.h"
#include "stages/engine/hooks.h"
#include "stages/engine/init_from.h"
#include "stages/engine/one_cycle.h"
#include "stages/engine/optimizer.h"
#include "stages/engine/rng.h"

namespace limoe::stages {

// Named loss terms; "loss" is the one backpropagated, every entry is logged.
using LossDict = std::map<std::string, torch::Tensor>;

// What a stage gives the trainer.
class Task {
 public:
  virtual ~Task() = default;
  // Called once, after torch::manual_seed(train.seed), on every rank.
  virtual std::shared_ptr<torch::nn::Module> build_model() = 0;
  virtual int64_t dataset_size() const = 0;
  // Builds this rank's share of one batch on a loader thread (see DataLoader::BuildFn): must be
  // thread-safe and draw randomness only from the items' seeds.
  virtual TrainBatch make_batch(const BatchPlan& plan) const = 0;
  // Forward pass and losses, on the main thread (torch's generator may be used: it is seeded per
  // rank and checkpointed). The mean over the batch keeps ranks' gradients averageable.
  virtual LossDict compute_loss(torch::nn::Module& model, const TrainBatch& batch) = 0;

  // Parameters the optimizer updates (default: all with requires_grad, dotted names). A stage
  // with a frozen teacher leaves it out here.
  virtual NamedParameters trainable_parameters(torch::nn::Module& model) const;
  // Parameter groups (default: the config's). E.g. SMS puts "backbone." at lr 0.001.
  virtual std::vector<ParamGroupConfig> param_groups(const OptimizerConfig& cfg) const { return cfg.groups; }
  // Before every step (default: model.train()); frozen parts can be put back into eval here.
  virtual void set_train_mode(torch::nn::Module& model) { model.train(); }
};

// What a stage with a frozen part returns from trainable_parameters: the parameters with
// requires_grad whose dotted name does not start with `frozen_prefix` (e.g. "image_encoder.").
NamedParameters trainable_parameters_except(torch::nn::Module& model, const std::string& frozen_prefix);

// "train": {"epochs", "max_steps", "batch_size", "num_workers", "prefetch", "seed", "shuffle",
//           "log_every", "checkpoint": {"every", "at_end", "keep_last"}}
struct CheckpointConfig {
  int64_t every = 0;   // steps; 0: only at the end
  bool at_end = true;
  int keep_last = 0;   // 0: keep all
};

struct TrainConfig {
  int64_t epochs = 1;
  int64_t max_steps = 0;  // > 0: the total steps (the schedule's T); epochs is then ignored
  int64_t batch_size = 2; // per rank
  int num_workers = 2;
  int prefetch = 4;
  uint64_t seed = 0;
  bool shuffle = true;
  int64_t log_every = 10;
  CheckpointConfig checkpoint;

  static TrainConfig read(config::ConfigObject obj);
};

// The engine's share of a stage config: "train", "optimizer", "scheduler" and optional
// "init_from" (each read strictly; the stage reads its other keys and calls root.finish()).
struct EngineConfig {
  TrainConfig train;
  OptimizerConfig optimizer;
  SchedulerConfig scheduler;
  std::optional<InitFromConfig> init_from;

  static EngineConfig read(config::ConfigObject& root);
};

// Run facts that are not part of the experiment's config.
struct RunOptions {
  std::string work_dir;          // checkpoints/, metrics.jsonl, config.json (required)
  // The subcommand (stages/registry.h) this run belongs to; every checkpoint records it as
  // extra.stage so that loaders read it instead of guessing from the config.
  std::string stage;
  // "": fresh run; "auto": resume from <work_dir>/checkpoints/last.ckpt when it exists;
  // otherwise the path of a checkpoint to resume from.
  std::string resume;
  nlohmann::json resolved_config = nlohmann::json::object();  // saved to work_dir and checkpoints
  std::shared_ptr<Distributed> distributed;  // null: one process
  bool progress = true;                      // progress bar / plain lines (lead rank)
  std::ostream* progress_stream = nullptr;   // null: stderr
  double progress_interval_s = 5.0;          // plain-line period off a terminal
  bool metrics_log = true;
  bool checkpoints = true;
  std::ostream* log_stream = nullptr;        // messages (lead rank); null: stderr
};

class Trainer {
 public:
  Trainer(Task& task, EngineConfig cfg, RunOptions opts);
  ~Trainer();

  // Extra hooks run after the built-in ones (progress, metrics log, checkpoints), in order added.
  void add_hook(std::shared_ptr<Hook> hook);
  // Runs until total_steps() (or a stop request). Throws on a non-finite loss, naming the step.
  // Holds <work_dir>/.lock while it runs (a second run on the folder is refused) and first removes
  // the *.tmp.<pid> files a killed run left in the work folder and checkpoints/. On SIGINT /
  // SIGTERM it finishes the current step, runs the hooks' on_interrupt (a checkpoint is saved)
  // and throws io::Interrupted (limoe/io/interrupt.h); docs/reliability.md section 5.
  void train();
  // Ends the run after the current step; after_train hooks still run (and the end checkpoint).
  void request_stop() { stop_requested_ = true; }

  // The whole state as a Checkpoint. Collective when distributed (gathers every rank's torch
  // generator state): call it on all ranks at the same step.
  Checkpoint make_checkpoint();
  // make_checkpoint + save on the lead rank + a barrier.
  void save_checkpoint(const std::string& path);

  Task& task() { return task_; }
  torch::nn::Module& model() { return *model_; }
  std::shared_ptr<torch::nn::Module> model_ptr() { return model_; }
  torch::optim::AdamW& optimizer() { return *optimizer_.optimizer; }
  const std::vector<ParamGroupInfo>& param_groups() const { return optimizer_.groups; }
  const LrSchedule& schedule() const { return *schedule_; }
  const EngineConfig& config() const { return cfg_; }
  const RunOptions& options() const { return opts_; }
  Distributed& distributed() { return *dist_; }
  bool is_lead() const { return dist_->is_lead(); }
  // Shared by every rank (same seed), checkpointed: for main-thread choices ranks must agree on.
  Rng& rng() { return rng_; }

  int64_t step() const { return step_; }
  int64_t epoch() const { return epoch_; }
  int64_t start_step() const { return start_step_; }   // step the run (re)started from
  int64_t total_steps() const { return total_steps_; }
  int64_t steps_per_epoch() const { return steps_per_epoch_; }
  // Seconds of training so far, earlier runs of a resumed training included.
  double elapsed_seconds() const;
  std::string checkpoint_dir() const;
  // Lead rank only: a line on the log stream.
  void log(const std::string& message) const;

 private:
  void setup();
  void remove_stale_temporaries();
  void resume_from(const std::string& path);
  StepResult run_step(TrainBatch& batch, double data_time);

  Task& task_;
  EngineConfig cfg_;
  RunOptions opts_;
  std::shared_ptr<Distributed> dist_;
  std::shared_ptr<torch::nn::Module> model_;
  NamedParameters params_;
  std::vector<torch::Tensor> param_tensors_;
  BuiltOptimizer optimizer_;
  std::unique_ptr<LrSchedule> schedule_;
  std::unique_ptr<DataLoader> loader_;
  std::vector<std::shared_ptr<Hook>> hooks_;
  Rng rng_;
  int64_t step_ = 0, epoch_ = 0, start_step_ = 0;
  int64_t total_steps_ = 0, steps_per_epoch_ = 0;
  double elapsed_before_ = 0.0;
  std::chrono::steady_clock::time_point started_;
  bool stop_requested_ = false;
  int interrupt_signal_ = 0;  // the stop signal any rank received (set after a step)
  bool set_up_ = false;
};

// Resolves RunOptions::resume to a checkpoint path ("" = start fresh); throws naming the path
// when an explicit checkpoint does not exist.
std::string resolve_resume(const std::string& resume, const std::string& work_dir);

}  // namespace limoe::stages

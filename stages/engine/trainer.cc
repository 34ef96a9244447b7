// Trainer: setup (seed, model, init_from, optimizer, schedule, broadcast, resume), then the loop
// with its hook points. Resume is bit-identical because everything random is either a pure
// function of (seed, epoch, item) or restored from the checkpoint.
#include "stages/engine/trainer.h"

#include <signal.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"
#include "limoe/io/dir_lock.h"
#include "limoe/io/interrupt.h"

namespace limoe::stages {
namespace fs = std::filesystem;

NamedParameters Task::trainable_parameters(torch::nn::Module& model) const {
  NamedParameters out;
  for (const auto& p : model.named_parameters(true))
    if (p.value().requires_grad()) out.emplace_back(p.key(), p.value());
  return out;
}

NamedParameters trainable_parameters_except(torch::nn::Module& model, const std::string& frozen_prefix) {
  NamedParameters out;
  for (const auto& p : model.named_parameters(true)) {
    if (p.key().rfind(frozen_prefix, 0) == 0) continue;
    if (p.value().requires_grad()) out.emplace_back(p.key(), p.value());
  }
  return out;
}

TrainConfig TrainConfig::read(config::ConfigObject obj) {
  TrainConfig c;
  c.epochs = obj.get<int64_t>("epochs", c.epochs);
  c.max_steps = obj.get<int64_t>("max_steps", c.max_steps);
  c.batch_size = obj.get<int64_t>("batch_size", c.batch_size);
  c.num_workers = obj.get<int>("num_workers", c.num_workers);
  c.prefetch = obj.get<int>("prefetch", c.prefetch);
  const int64_t seed = obj.get<int64_t>("seed", 0);
  c.shuffle = obj.get<bool>("shuffle", c.shuffle);
  c.log_every = obj.get<int64_t>("log_every", c.log_every);
  if (c.epochs < 1) obj.fail("epochs", "must be >= 1");
  if (c.max_steps < 0) obj.fail("max_steps", "must be >= 0");
  if (c.batch_size < 1) obj.fail("batch_size", "must be >= 1");
  if (c.batch_size > 65536) obj.fail("batch_size", "must be <= 65536");
  if (c.num_workers < 0 || c.num_workers > 256) obj.fail("num_workers", "must be in [0, 256]");
  if (c.prefetch < 1 || c.prefetch > 4096) obj.fail("prefetch", "must be in [1, 4096]");
  if (seed < 0) obj.fail("seed", "must be >= 0");
  if (c.log_every < 1) obj.fail("log_every", "must be >= 1");
  c.seed = static_cast<uint64_t>(seed);
  if (obj.has("checkpoint")) {
    auto ck = obj.object("checkpoint");
    c.checkpoint.every = ck.get<int64_t>("every", c.checkpoint.every);
    c.checkpoint.at_end = ck.get<bool>("at_end", c.checkpoint.at_end);
    c.checkpoint.keep_last = ck.get<int>("keep_last", c.checkpoint.keep_last);
    if (c.checkpoint.every < 0) ck.fail("every", "must be >= 0");
    if (c.checkpoint.keep_last < 0) ck.fail("keep_last", "must be >= 0");
    ck.finish();
  }
  obj.finish();
  return c;
}

EngineConfig EngineConfig::read(config::ConfigObject& root) {
  EngineConfig c;
  if (root.has("train")) c.train = TrainConfig::read(root.object("train"));
  if (root.has("optimizer")) c.optimizer = OptimizerConfig::read(root.object("optimizer"));
  if (root.has("scheduler")) c.scheduler = SchedulerConfig::read(root.object("scheduler"));
  if (root.has("init_from") && !root.raw("init_from").is_null()) c.init_from = InitFromConfig::read(root.object("init_from"));
  return c;
}

std::string resolve_resume(const std::string& resume, const std::string& work_dir) {
  if (resume.empty()) return "";
  if (resume == "auto") {
    const fs::path last = fs::path(work_dir) / "checkpoints" / "last.ckpt";
    return fs::exists(last) ? last.string() : "";
  }
  if (!fs::exists(resume)) throw std::runtime_error(resume + ": --resume: no such checkpoint");
  if (fs::is_directory(resume)) {
    const fs::path last = fs::path(resume) / "checkpoints" / "last.ckpt";
    if (!fs::exists(last)) throw std::runtime_error(resume + ": --resume: a folder without checkpoints/last.ckpt");
    return last.string();
  }
  return resume;
}

Trainer::Trainer(Task& task, EngineConfig cfg, RunOptions opts)
    : task_(task), cfg_(std::move(cfg)), opts_(std::move(opts)), rng_(cfg_.train.seed) {
  if (opts_.work_dir.empty()) throw std::runtime_error("trainer: no work folder given");
  dist_ = opts_.distributed ? opts_.distributed : init_distributed(1, 0, "127.0.0.1", 0);
  if (opts_.progress && dist_->is_lead())
    hooks_.push_back(std::make_shared<ProgressHook>(opts_.progress_stream, opts_.progress_interval_s));
  if (opts_.metrics_log) hooks_.push_back(std::make_shared<MetricsLogHook>(cfg_.train.log_every));
  if (opts_.checkpoints)
    hooks_.push_back(std::make_shared<CheckpointHook>(cfg_.train.checkpoint.every, cfg_.train.checkpoint.at_end,
                                                      cfg_.train.checkpoint.keep_last));
}

Trainer::~Trainer() = default;

void Trainer::add_hook(std::shared_ptr<Hook> hook) { hooks_.push_back(std::move(hook)); }

std::string Trainer::checkpoint_dir() const { return (fs::path(opts_.work_dir) / "checkpoints").string(); }

double Trainer::elapsed_seconds() const {
  return elapsed_before_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
}

void Trainer::log(const std::string& message) const {
  if (!dist_->is_lead()) return;
  std::ostream& os = opts_.log_stream ? *opts_.log_stream : std::cerr;
  os << "[train] " << message << "\n" << std::flush;
}

void Trainer::setup() {
  const auto& tc = cfg_.train;
  started_ = std::chrono::steady_clock::now();
  torch::manual_seed(tc.seed);
  model_ = task_.build_model();
  if (!model_) throw std::runtime_error("trainer: the task built no model");

  const std::string resume = resolve_resume(opts_.resume, opts_.work_dir);
  if (resume.empty() && fs::exists(fs::path(opts_.work_dir) / "checkpoints" / "last.ckpt"))
    log("note: " + opts_.work_dir + " holds checkpoints of an earlier run; this fresh run overwrites its log and "
        "last.ckpt (resume with --resume auto)");
  if (cfg_.init_from && resume.empty()) {
    const auto report = init_from(*model_, *cfg_.init_from);
    log("init_from " + cfg_.init_from->path + ": " + report.summary());
  } else if (cfg_.init_from) {
    log("init_from skipped: resuming from " + resume);
  }

  params_ = task_.trainable_parameters(*model_);
  param_tensors_.clear();
  for (const auto& p : params_) param_tensors_.push_back(p.second);
  optimizer_ = build_optimizer(params_, cfg_.optimizer, task_.param_groups(cfg_.optimizer));

  DataLoaderOptions lo;
  lo.dataset_size = task_.dataset_size();
  lo.batch_size = tc.batch_size;
  lo.world_size = dist_->world_size();
  lo.rank = dist_->rank();
  lo.shuffle = tc.shuffle;
  lo.seed = tc.seed;
  lo.num_workers = tc.num_workers;
  lo.prefetch = std::max(tc.prefetch, 1);
  const int64_t global_batch = tc.batch_size * dist_->world_size();
  if (lo.dataset_size < global_batch)
    throw std::runtime_error(
        "the training data (data.train after its split_file, percent and max_scans) has " +
        std::to_string(lo.dataset_size) + " scan(s), fewer than one batch of " + std::to_string(global_batch) +
        " (train.batch_size " + std::to_string(tc.batch_size) + " x " + std::to_string(dist_->world_size()) +
        " rank(s)); allowed: train.batch_size <= " + std::to_string(lo.dataset_size / std::max(1, dist_->world_size())) +
        ", or a data.train.percent / max_scans that keeps at least " + std::to_string(global_batch) + " scans");
  loader_ = std::make_unique<DataLoader>(lo, [this](const BatchPlan& plan) { return task_.make_batch(plan); });
  steps_per_epoch_ = loader_->batches_per_epoch();
  total_steps_ = tc.max_steps > 0 ? tc.max_steps : tc.epochs * steps_per_epoch_;

  std::vector<double> max_lrs;
  for (const auto& g : optimizer_.groups) max_lrs.push_back(g.max_lr);
  schedule_ = std::make_unique<LrSchedule>(cfg_.scheduler, total_steps_, max_lrs);

  // Rank 0's initial weights everywhere; then a distinct torch stream per rank (dropout masks).
  dist_->broadcast_module(*model_);
  torch::manual_seed(mix_seed(tc.seed, static_cast<uint64_t>(dist_->rank()), 0x7e57));

  if (dist_->is_lead()) {
    fs::create_directories(opts_.work_dir);
    io::write_text_atomically((fs::path(opts_.work_dir) / "config.json").string(), opts_.resolved_config.dump(2) + "\n");
  }
  if (!resume.empty()) resume_from(resume);
  start_step_ = step_;
  set_up_ = true;
}

void Trainer::resume_from(const std::string& path) {
  const Checkpoint c = load_checkpoint(path);
  const auto& sch = c.scheduler;
  // The reader checked that scheduler and extra are JSON objects; their members are ours to check.
  if (sch.contains("total_steps") && !sch["total_steps"].is_number_integer())
    throw std::runtime_error(path + ": unreadable checkpoint field \"scheduler\": total_steps is a " +
                             std::string(sch["total_steps"].type_name()) + ", not an integer");
  if (c.extra.contains("elapsed_s") && !c.extra["elapsed_s"].is_number())
    throw std::runtime_error(path + ": unreadable checkpoint field \"extra\": elapsed_s is a " +
                             std::string(c.extra["elapsed_s"].type_name()) + ", not a number");
  if (sch.contains("total_steps") && sch["total_steps"].get<int64_t>() != total_steps_)
    throw std::runtime_error(path + ": cannot resume: the checkpoint's schedule has " +
                             std::to_string(sch["total_steps"].get<int64_t>()) + " total steps, this config gives " +
                             std::to_string(total_steps_) + " (use init_from to start a new schedule)");
  if (c.data_seed != cfg_.train.seed)
    throw std::runtime_error(path + ": cannot resume: the checkpoint's seed " + std::to_string(c.data_seed) +
                             " differs from train.seed " + std::to_string(cfg_.train.seed));
  if (c.step > total_steps_)
    throw std::runtime_error(path + ": cannot resume: step " + std::to_string(c.step) + " is past the end (" +
                             std::to_string(total_steps_) + ")");
  load_module_state(*model_, c.model, path);
  load_optimizer_state(*optimizer_.optimizer, c.optimizer, path);
  const size_t r = static_cast<size_t>(dist_->rank());
  if (c.torch_rng.size() == static_cast<size_t>(dist_->world_size())) {
    set_torch_rng_state(c.torch_rng[r], path);
  } else {
    log("warning: " + path + " was written by " + std::to_string(c.torch_rng.size()) + " rank(s), this run has " +
        std::to_string(dist_->world_size()) + ": torch generators reseeded (not bit-identical)");
    torch::manual_seed(mix_seed(cfg_.train.seed, r, static_cast<uint64_t>(c.step)));
  }
  rng_.set_state(c.rng_state);
  step_ = c.step;
  epoch_ = step_ / steps_per_epoch_;
  elapsed_before_ = c.extra.value("elapsed_s", 0.0);
  log("resumed from " + path + " at step " + std::to_string(step_) + " (epoch " + std::to_string(epoch_) + ")");
}

Checkpoint Trainer::make_checkpoint() {
  Checkpoint c;
  c.step = step_;
  c.epoch = step_ / steps_per_epoch_;
  c.config = opts_.resolved_config.dump();
  c.model = module_state(*model_);
  c.optimizer = optimizer_state(*optimizer_.optimizer);
  c.scheduler = {{"type", schedule_->config().type},
                 {"total_steps", total_steps_},
                 {"max_lrs", schedule_->max_lrs()},
                 {"next_lrs", schedule_->lrs_at(step_)}};
  // Every rank's generator (uint8 state) travels as int64 so Gloo sees a plain integer type.
  const auto mine = torch_rng_state().to(torch::kInt64);
  for (auto& s : dist_->all_gather(mine)) c.torch_rng.push_back(s.to(torch::kUInt8));
  c.rng_state = rng_.state();
  c.data_seed = cfg_.train.seed;
  nlohmann::json groups = nlohmann::json::array();
  for (const auto& g : optimizer_.groups)
    groups.push_back({{"name", g.name}, {"max_lr", g.max_lr}, {"parameters", g.parameters.size()}});
  c.extra = {{"elapsed_s", elapsed_seconds()},
             {"world_size", dist_->world_size()},
             {"steps_per_epoch", steps_per_epoch_},
             {"param_groups", groups}};
  if (!opts_.stage.empty()) c.extra["stage"] = opts_.stage;
  return c;
}

void Trainer::save_checkpoint(const std::string& path) {
  Checkpoint c = make_checkpoint();
  // Only the lead writes; its outcome travels to every rank in place of a bare barrier, so a
  // failed write (full disk) ends all ranks with an error instead of leaving the others waiting
  // for a lead that is gone (they used to sit in the barrier until the group timed out).
  std::string error;
  if (dist_->is_lead()) {
    try {
      stages::save_checkpoint(path, c);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  torch::Tensor failed = torch::full({1}, error.empty() ? 0.0f : 1.0f);
  dist_->broadcast(failed, 0);
  if (!error.empty()) throw std::runtime_error(error);
  if (failed.item<float>() != 0.0f)
    throw std::runtime_error(path + ": rank 0 could not write this checkpoint (its own message says why); rank " +
                             std::to_string(dist_->rank()) + " stops with it");
}

StepResult Trainer::run_step(TrainBatch& batch, double data_time) {
  const auto t0 = std::chrono::steady_clock::now();
  StepResult r;
  r.epoch = epoch_;
  r.batch_in_epoch = step_ % steps_per_epoch_;
  task_.set_train_mode(*model_);
  schedule_->apply(*optimizer_.optimizer, step_);
  r.lrs = schedule_->lrs_at(step_);
  optimizer_.optimizer->zero_grad();
  LossDict losses = task_.compute_loss(*model_, batch);
  auto it = losses.find("loss");
  if (it == losses.end() || !it->second.defined() || it->second.numel() != 1)
    throw std::runtime_error("trainer: the task's loss dict needs a scalar \"loss\" entry");
  const double local_loss = it->second.item<double>();
  if (!std::isfinite(local_loss))
    throw std::runtime_error("trainer: step " + std::to_string(step_ + 1) + " (epoch " + std::to_string(epoch_) +
                             ", batch " + std::to_string(r.batch_in_epoch) + "): loss is " + std::to_string(local_loss) +
                             " on rank " + std::to_string(dist_->rank()));
  it->second.backward();
  dist_->average_gradients(param_tensors_);
  if (cfg_.optimizer.clip_grad_norm > 0) r.grad_norm = clip_grad_norm(param_tensors_, cfg_.optimizer.clip_grad_norm);
  optimizer_.optimizer->step();
  ++step_;

  std::vector<std::string> names;
  std::vector<double> values;
  for (const auto& [name, t] : losses) {
    if (!t.defined() || t.numel() != 1) continue;
    names.push_back(name);
    values.push_back(t.detach().item<double>());
  }
  // A stop signal on any rank stops every rank after this step: the flag rides on the average.
  const int signal_here = io::InterruptGuard::pending();
  values.push_back(signal_here ? 1.0 : 0.0);
  values = dist_->average(values);
  if (values.back() > 0.0 && !interrupt_signal_) interrupt_signal_ = signal_here ? signal_here : SIGTERM;
  values.pop_back();
  for (size_t i = 0; i < names.size(); ++i) r.losses[names[i]] = values[i];
  r.step = step_;
  r.data_time = data_time;
  r.samples = batch.size() * dist_->world_size();
  r.compute_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

void Trainer::remove_stale_temporaries() {
  // Files a killed run left half-written (the atomic writer's <name>.tmp.<pid>): no run writes
  // here now (this run holds the folder's lock), so none of them is in use.
  int64_t bytes = 0;
  std::vector<std::string> removed;
  for (const fs::path& dir : {fs::path(opts_.work_dir), fs::path(checkpoint_dir())}) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) continue;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string name = e.path().filename().string();
      const auto at = name.rfind(".tmp.");
      if (at == std::string::npos || at + 5 >= name.size()) continue;
      if (name.find_first_not_of("0123456789", at + 5) != std::string::npos) continue;
      std::error_code size_ec;
      const auto size = e.is_regular_file(size_ec) ? e.file_size(size_ec) : 0;
      if (fs::remove(e.path(), ec)) {
        bytes += static_cast<int64_t>(size);
        removed.push_back(fs::relative(e.path(), opts_.work_dir, size_ec).string());
      }
    }
  }
  if (removed.empty()) return;
  std::string list;
  for (const auto& r : removed) list += (list.empty() ? "" : ", ") + r;
  log("removed " + std::to_string(removed.size()) + " stale temporary file(s) of an interrupted run (" +
      std::to_string(bytes) + " bytes): " + list);
}

void Trainer::train() {
  if (set_up_) throw std::runtime_error("trainer: train() runs once per Trainer");
  // One run per work folder: the lead rank holds <work_dir>/.lock for the whole run.
  std::unique_ptr<io::DirLock> lock;
  if (dist_->is_lead()) {
    lock = std::make_unique<io::DirLock>(opts_.work_dir, "training run");
    remove_stale_temporaries();
  }
  io::InterruptGuard interrupts;
  setup();
  for (auto& h : hooks_) h->before_train(*this);
  while (step_ < total_steps_ && !stop_requested_ && !interrupt_signal_) {
    epoch_ = step_ / steps_per_epoch_;
    loader_->start_epoch(epoch_, step_ % steps_per_epoch_);
    for (auto& h : hooks_) h->before_epoch(*this);
    bool epoch_done = true;
    for (;;) {
      if (step_ >= total_steps_ || stop_requested_ || interrupt_signal_) {
        epoch_done = step_ % steps_per_epoch_ == 0;
        break;
      }
      const auto t0 = std::chrono::steady_clock::now();
      TrainBatch batch;
      if (!loader_->next(batch)) break;
      const double data_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      for (auto& h : hooks_) h->before_step(*this);
      const StepResult r = run_step(batch, data_time);
      for (auto& h : hooks_) h->after_step(*this, r);
    }
    loader_->stop();
    if (interrupt_signal_) break;
    if (epoch_done) for (auto& h : hooks_) h->after_epoch(*this);
  }
  if (interrupt_signal_) {
    // Stopped by SIGINT / SIGTERM: keep the state (checkpoint, metrics), skip the end-of-run work.
    for (auto& h : hooks_) h->on_interrupt(*this);
    const std::string sig = io::signal_name(interrupt_signal_);
    const bool saved = opts_.checkpoints && step_ > start_step_;
    throw io::Interrupted(interrupt_signal_,
                          sig + " at step " + std::to_string(step_) + " of " + std::to_string(total_steps_) + ": " +
                              (saved ? "checkpoint saved to " + checkpoint_dir() + "/last.ckpt; continue with --resume auto"
                                     : std::string("no step done since the start, nothing to save")));
  }
  for (auto& h : hooks_) h->after_train(*this);
}

}  // namespace limoe::stages

// The trainer on a tiny seeded regression task: hook order, falling loss, logs, checkpoints,
// bit-identical resume against an uninterrupted run, init_from, errors.
#include <filesystem>
#include <sstream>

#include "limoe/io/atomic_file.h"
#include "stages/engine/metrics_log.h"
#include "stages/engine/trainer.h"
#include "tests/stages/engine_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::EngineConfig;
using limoe::stages::RunOptions;
using limoe::stages::StepResult;
using limoe::stages::Trainer;

// Records every hook call and every step's losses; can stop the run after a given step.
struct RecordingHook : limoe::stages::Hook {
  std::vector<std::string> events;
  std::map<int64_t, double> loss;
  std::map<int64_t, std::vector<double>> lrs;
  int64_t stop_after = -1;
  void before_train(Trainer&) override { events.push_back("before_train"); }
  void after_train(Trainer&) override { events.push_back("after_train"); }
  void before_epoch(Trainer& t) override { events.push_back("before_epoch " + std::to_string(t.epoch())); }
  void after_epoch(Trainer& t) override { events.push_back("after_epoch " + std::to_string(t.epoch())); }
  void before_step(Trainer&) override { events.push_back("before_step"); }
  void after_step(Trainer& t, const StepResult& r) override {
    events.push_back("after_step");
    loss[r.step] = r.losses.at("loss");
    lrs[r.step] = r.lrs;
    if (r.step == stop_after) t.request_stop();
  }
};

RunOptions quiet_options(const fs::path& dir) { return limoe::test::quiet_tiny_run(dir); }

size_t count(const std::vector<std::string>& v, const std::string& s) {
  return static_cast<size_t>(std::count(v.begin(), v.end(), s));
}

}  // namespace

TEST_CASE("Trainer: hook order, falling loss, metrics log, checkpoints, config", "[stages][trainer]") {
  const auto dir = limoe::test::scratch_dir("trainer_basic");
  limoe::test::TinyTask task(64, 0.0);
  EngineConfig cfg = limoe::test::tiny_engine_config(8, 6, 2);  // 8 steps per epoch, 48 steps
  cfg.train.checkpoint.every = 20;
  cfg.train.checkpoint.keep_last = 2;
  cfg.train.log_every = 5;
  cfg.optimizer.lr = 0.1;  // the regression needs a few large steps to get going in 48
  cfg.optimizer.groups[0].lr_mult = 0.3;
  auto opts = quiet_options(dir);
  std::ostringstream progress;
  opts.progress = true;
  opts.progress_stream = &progress;
  opts.progress_interval_s = 0.0;
  Trainer trainer(task, cfg, opts);
  auto rec = std::make_shared<RecordingHook>();
  trainer.add_hook(rec);
  trainer.train();

  CHECK(trainer.total_steps() == 48);
  CHECK(trainer.steps_per_epoch() == 8);
  const auto& ev = rec->events;
  REQUIRE(ev.size() == 2 + 2 * 6 + 2 * 48);
  CHECK(ev.front() == "before_train");
  CHECK(ev[1] == "before_epoch 0");
  CHECK(ev[2] == "before_step");
  CHECK(ev[3] == "after_step");
  CHECK(ev[ev.size() - 2] == "after_epoch 5");
  CHECK(ev.back() == "after_train");
  CHECK(count(ev, "before_step") == 48);
  CHECK(count(ev, "after_epoch 3") == 1);

  // The loss falls: mean of the last epoch well below the first.
  double first = 0, last = 0;
  for (int s = 1; s <= 8; ++s) first += rec->loss[s], last += rec->loss[40 + s];
  CHECK(last < 0.5 * first);
  // lr follows the schedule per group: backbone at 0.1 x.
  REQUIRE(trainer.param_groups().size() == 2);
  CHECK(trainer.param_groups()[0].max_lr == Approx(0.03));
  CHECK(rec->lrs[1][0] == Approx(0.03 / 25));
  CHECK(rec->lrs[1][1] == Approx(0.1 / 25));
  CHECK(rec->lrs[11][1] == Approx(trainer.schedule().lr_at(10, 0.1)));
  CHECK(rec->lrs[11][0] == Approx(trainer.schedule().lr_at(10, 0.03)));

  // JSONL log: steps 5, 10, ..., 45 and the last step 48.
  const auto log = limoe::stages::read_jsonl((dir / "metrics.jsonl").string());
  REQUIRE(log.size() == 10);
  CHECK(log[0]["step"] == 5);
  CHECK(log[9]["step"] == 48);
  CHECK(log[9]["epoch"] == 5);
  for (const char* key : {"lr", "lrs", "losses", "time", "throughput", "data_time", "compute_time"})
    CHECK(log[3].contains(key));
  double mean5 = 0;
  for (int s = 1; s <= 5; ++s) mean5 += rec->loss[s] / 5;
  CHECK(log[0]["losses"]["loss"].get<double>() == Approx(mean5));
  CHECK(log[0]["losses"].contains("mae"));
  CHECK(log[1]["lr"].get<double>() == Approx(trainer.schedule().lr_at(9, 0.03)));
  CHECK(log[2]["throughput"].get<double>() > 0);

  // Checkpoints at 20, 40 and the end (48); keep_last 2 removed step 20.
  const fs::path ck = dir / "checkpoints";
  CHECK_FALSE(fs::exists(ck / "step_00000020.ckpt"));
  CHECK(fs::exists(ck / "step_00000040.ckpt"));
  CHECK(fs::exists(ck / "step_00000048.ckpt"));
  // last.ckpt is a plain file with the newest step file's bytes (a hard link), not a symlink.
  CHECK_FALSE(fs::is_symlink(ck / "last.ckpt"));
  CHECK(fs::is_regular_file(ck / "last.ckpt"));
  CHECK(limoe::io::read_file((ck / "last.ckpt").string()) == limoe::io::read_file((ck / "step_00000048.ckpt").string()));
  const auto c = limoe::stages::load_checkpoint((ck / "last.ckpt").string());
  CHECK(c.step == 48);
  CHECK(c.epoch == 6);
  CHECK(nlohmann::json::parse(c.config)["stage"] == "tiny");
  CHECK(c.extra["param_groups"].size() == 2);
  CHECK(c.model.size() == 4);
  CHECK(c.model[0].second.equal(task.net->backbone->weight));
  CHECK(nlohmann::json::parse(limoe::io::read_file((dir / "config.json").string()))["stage"] == "tiny");

  // Progress: plain lines (not a terminal) with count, rate and loss.
  const std::string p = progress.str();
  CHECK(p.find("train ") != std::string::npos);
  CHECK(p.find("48/48") != std::string::npos);
  CHECK(p.find("/s") != std::string::npos);
  CHECK(p.find("loss ") != std::string::npos);
}

TEST_CASE("Resume continues bit-identically: steps k+1..k+3 equal the uninterrupted run",
          "[stages][trainer][checkpoint][determinism]") {
  // 24 items, batch 4: 6 steps per epoch, 2 epochs; dropout on; data shuffled and seeded.
  const auto cfg = limoe::test::tiny_engine_config(4, 2, 0);
  const int64_t k = 5;  // mid-epoch, and the next steps cross into epoch 1

  const auto dir_a = limoe::test::scratch_dir("resume_a");
  limoe::test::TinyTask task_a(24, 0.3);
  Trainer a(task_a, cfg, quiet_options(dir_a));
  auto rec_a = std::make_shared<RecordingHook>();
  a.add_hook(rec_a);
  a.train();
  REQUIRE(rec_a->loss.size() == 12);

  const auto dir_b = limoe::test::scratch_dir("resume_b");
  auto cfg_b = cfg;
  cfg_b.train.num_workers = 2;  // worker count must not matter either
  {
    limoe::test::TinyTask task_b(24, 0.3);
    Trainer b(task_b, cfg_b, quiet_options(dir_b));
    auto rec_b = std::make_shared<RecordingHook>();
    rec_b->stop_after = k;
    b.add_hook(rec_b);
    b.train();
    REQUIRE(rec_b->loss.size() == static_cast<size_t>(k));
    for (int64_t s = 1; s <= k; ++s) CHECK(rec_b->loss[s] == rec_a->loss[s]);
  }
  REQUIRE(fs::exists(dir_b / "checkpoints" / "step_00000005.ckpt"));

  auto cfg_c = cfg;
  cfg_c.train.num_workers = 3;
  limoe::test::TinyTask task_c(24, 0.3);
  auto opts_c = quiet_options(dir_b);
  opts_c.resume = "auto";
  Trainer c(task_c, cfg_c, opts_c);
  auto rec_c = std::make_shared<RecordingHook>();
  c.add_hook(rec_c);
  c.train();
  CHECK(c.start_step() == k);
  REQUIRE(rec_c->loss.count(k + 1) == 1);
  for (int64_t s = k + 1; s <= k + 3; ++s) {
    INFO("step " << s);
    CHECK(rec_c->loss[s] == rec_a->loss[s]);  // exactly equal, not approximately
  }
  for (int64_t s = k + 4; s <= 12; ++s) CHECK(rec_c->loss[s] == rec_a->loss[s]);
  CHECK(task_c.net->backbone->weight.equal(task_a.net->backbone->weight));
  CHECK(task_c.net->head->bias.equal(task_a.net->head->bias));
  // Dropout was live (so equality needed the restored torch generator): two training-mode
  // forwards of the same input differ.
  task_a.net->train();
  const auto x = torch::randn({8, 4});
  CHECK_FALSE(task_a.net->forward(x).equal(task_a.net->forward(x)));

  // The resumed run's log reads as one run: steps 1..12 once each.
  const auto log = limoe::stages::read_jsonl((dir_b / "metrics.jsonl").string());
  REQUIRE(log.size() == 12);
  for (size_t i = 0; i < log.size(); ++i) CHECK(log[i]["step"] == static_cast<int64_t>(i + 1));
  CHECK(log[k]["losses"]["loss"].get<double>() == rec_a->loss[k + 1]);
}

TEST_CASE("Resume refuses a changed schedule or seed, naming the file", "[stages][trainer][errors]") {
  const auto dir = limoe::test::scratch_dir("resume_refuse");
  auto cfg = limoe::test::tiny_engine_config(4, 1, 0);
  {
    limoe::test::TinyTask task(16, 0.0);
    Trainer t(task, cfg, quiet_options(dir));
    t.train();
  }
  const std::string last = (dir / "checkpoints" / "last.ckpt").string();
  auto longer = cfg;
  longer.train.epochs = 3;
  limoe::test::TinyTask task(16, 0.0);
  auto opts = quiet_options(dir);
  opts.resume = last;
  CHECK_THROWS_WITH(Trainer(task, longer, opts).train(),
                    Catch::Contains(last) && Catch::Contains("4 total steps, this config gives 12"));
  auto reseeded = cfg;
  reseeded.train.seed = 99;
  CHECK_THROWS_WITH(Trainer(task, reseeded, opts).train(), Catch::Contains("seed"));
  // Members of the schedule and extra facts of another type: named, not a raw nlohmann message.
  auto mistyped = limoe::stages::load_checkpoint(last);
  mistyped.scheduler["total_steps"] = "4";
  const std::string bad_schedule = (dir / "bad_schedule.ckpt").string();
  limoe::stages::save_checkpoint(bad_schedule, mistyped);
  opts.resume = bad_schedule;
  CHECK_THROWS_WITH(Trainer(task, cfg, opts).train(),
                    Catch::StartsWith(bad_schedule + ": unreadable checkpoint field \"scheduler\": total_steps is a string"));
  mistyped.scheduler["total_steps"] = 4;
  mistyped.extra["elapsed_s"] = nullptr;
  limoe::stages::save_checkpoint(bad_schedule, mistyped);
  CHECK_THROWS_WITH(Trainer(task, cfg, opts).train(),
                    Catch::StartsWith(bad_schedule + ": unreadable checkpoint field \"extra\": elapsed_s is a null"));
  opts.resume = (dir / "nope.ckpt").string();
  CHECK_THROWS_WITH(Trainer(task, cfg, opts).train(), Catch::Contains("nope.ckpt: --resume: no such checkpoint"));
}

TEST_CASE("init_from through the engine config loads another run's weights", "[stages][trainer][init_from]") {
  const auto src_dir = limoe::test::scratch_dir("init_src");
  limoe::test::TinyTask src(16, 0.0);
  Trainer(src, limoe::test::tiny_engine_config(4, 1, 0), quiet_options(src_dir)).train();

  nlohmann::json j = nlohmann::json::parse(R"({"train": {"batch_size": 4, "epochs": 1, "num_workers": 0, "seed": 3},
      "optimizer": {"lr": 0.01}, "scheduler": {"type": "constant"},
      "init_from": {"path": "", "map": {"backbone.": "backbone.", "head.": null}, "allow_missing": ["head."]}})");
  j["init_from"]["path"] = (src_dir / "checkpoints" / "last.ckpt").string();
  limoe::config::ConfigObject root(j, "", "tiny.json");
  const auto cfg = EngineConfig::read(root);
  root.finish();
  REQUIRE(cfg.init_from.has_value());

  struct CheckInit : limoe::stages::Hook {
    torch::Tensor expect_backbone;
    bool matched = false;
    void before_train(Trainer& t) override {
      auto* net = dynamic_cast<limoe::test::TinyNetImpl*>(&t.model());
      matched = net && net->backbone->weight.equal(expect_backbone);
    }
  };
  auto hook = std::make_shared<CheckInit>();
  hook->expect_backbone = src.net->backbone->weight.detach().clone();
  limoe::test::TinyTask dst(16, 0.0);
  Trainer t(dst, cfg, quiet_options(limoe::test::scratch_dir("init_dst")));
  t.add_hook(hook);
  t.train();
  CHECK(hook->matched);
}

TEST_CASE("Engine config is strict; a non-finite loss stops the run naming the step", "[stages][trainer][errors]") {
  nlohmann::json j = nlohmann::json::parse(R"({"train": {"batchsize": 4}})");
  limoe::config::ConfigObject root(j, "", "tiny.json");
  CHECK_THROWS_WITH(EngineConfig::read(root), Catch::Contains("tiny.json: train.batchsize: unknown key"));
  nlohmann::json k = nlohmann::json::parse(R"({"train": {"checkpoint": {"evry": 4}}})");
  limoe::config::ConfigObject root2(k, "", "tiny.json");
  CHECK_THROWS_WITH(EngineConfig::read(root2), Catch::Contains("train.checkpoint.evry: unknown key"));

  struct NanTask : limoe::test::TinyTask {
    NanTask() : TinyTask(16, 0.0) {}
    limoe::stages::LossDict compute_loss(torch::nn::Module& m, const limoe::stages::TrainBatch& b) override {
      auto d = TinyTask::compute_loss(m, b);
      if (calls++ == 2) d["loss"] = d["loss"] * std::numeric_limits<float>::quiet_NaN();
      return d;
    }
    int calls = 0;
  };
  NanTask task;
  Trainer t(task, limoe::test::tiny_engine_config(4, 1, 0), quiet_options(limoe::test::scratch_dir("nan")));
  CHECK_THROWS_WITH(t.train(), Catch::Contains("step 3") && Catch::Contains("loss is") && Catch::Contains("nan"));
}

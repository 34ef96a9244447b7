// best.ckpt / last.ckpt on the tiny engine task: a hand-fed validation mIoU sequence picks the
// step best.ckpt holds; both files are plain files that survive `cp -r` of the run folder as
// loadable checkpoints; --resume auto works from the copy and keeps the earlier best.
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>

#include "limoe/io/atomic_file.h"
#include "stages/engine/best_checkpoint.h"
#include "stages/engine/checkpoint.h"
#include "stages/engine/trainer.h"
#include "tests/stages/engine_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::BestCheckpointHook;
using limoe::stages::Trainer;

// Stops the run after a given step (an interruption the resume then continues).
struct StopAfterStep : limoe::stages::Hook {
  int64_t step;
  explicit StopAfterStep(int64_t s) : step(s) {}
  void after_step(Trainer& t, const limoe::stages::StepResult& r) override {
    if (r.step == step) t.request_stop();
  }
};

// The "evaluation" of each epoch-end step: a fixed mIoU by step, as an eval hook's last() reports it.
std::shared_ptr<BestCheckpointHook> fed_hook(Trainer& t, const std::map<int64_t, double>& miou_by_step) {
  return std::make_shared<BestCheckpointHook>([&t, miou_by_step]() -> nlohmann::json {
    auto it = miou_by_step.find(t.step());
    if (it == miou_by_step.end()) return nullptr;
    return {{"step", t.step()}, {"miou", it->second}};
  });
}

int64_t ckpt_step_of(const fs::path& ckpt) { return limoe::stages::load_checkpoint(ckpt.string()).step; }

}  // namespace

TEST_CASE("best.ckpt holds the step of the best validation mIoU; last.ckpt and best.ckpt survive cp -r",
          "[stages][trainer][checkpoint][best]") {
  // 16 items, batch 4: 4 steps per epoch, 5 epochs; step files at 8, 16 and the end (20).
  const auto dir = limoe::test::scratch_dir("best_ckpt");
  auto cfg = limoe::test::tiny_engine_config(4, 5, 0);
  cfg.train.checkpoint.every = 8;
  limoe::test::TinyTask task(16, 0.0);
  Trainer trainer(task, cfg, limoe::test::quiet_tiny_run(dir));
  // Epoch ends 4, 8, 12, 16, 20: the best (35) is first reached at step 12, where no step file is
  // written (best.ckpt saved for it), then tied at 16 (the earlier step stays).
  auto best = fed_hook(trainer, {{4, 10.0}, {8, 20.0}, {12, 35.0}, {16, 35.0}, {20, 30.0}});
  trainer.add_hook(best);
  trainer.train();
  CHECK(best->best_step() == 12);
  CHECK(best->best_miou() == 35.0);
  const fs::path ck = dir / "checkpoints";
  for (const char* f : {"best.ckpt", "last.ckpt"}) {
    INFO(f);
    CHECK(fs::is_regular_file(fs::symlink_status(ck / f)));
  }
  CHECK(ckpt_step_of(ck / "best.ckpt") == 12);
  CHECK(ckpt_step_of(ck / "last.ckpt") == 20);
  const nlohmann::json rec = nlohmann::json::parse(limoe::io::read_file((ck / "best.json").string()));
  CHECK(rec["step"] == 12);
  CHECK(rec["miou"] == 35.0);

  // A best reached where the step file exists is its hard link: same bytes, no second copy.
  const auto dir2 = limoe::test::scratch_dir("best_ckpt_linked");
  limoe::test::TinyTask task2(16, 0.0);
  Trainer t2(task2, cfg, limoe::test::quiet_tiny_run(dir2));
  auto best2 = fed_hook(t2, {{4, 10.0}, {8, 50.0}, {12, 35.0}, {16, 49.0}, {20, 30.0}});
  t2.add_hook(best2);
  t2.train();
  const fs::path ck2 = dir2 / "checkpoints";
  CHECK(ckpt_step_of(ck2 / "best.ckpt") == 8);
  CHECK(fs::equivalent(ck2 / "best.ckpt", ck2 / "step_00000008.ckpt"));
  CHECK(fs::equivalent(ck2 / "last.ckpt", ck2 / "step_00000020.ckpt"));

  // `cp -r` of the run folder: both names arrive as independent, loadable checkpoints.
  const fs::path copy = limoe::test::scratch_dir("best_ckpt_copy");
  fs::remove_all(copy);
  const std::string cmd = "cp -r '" + dir2.string() + "' '" + copy.string() + "'";
  REQUIRE(std::system(cmd.c_str()) == 0);
  CHECK(fs::is_regular_file(fs::symlink_status(copy / "checkpoints" / "best.ckpt")));
  CHECK(ckpt_step_of(copy / "checkpoints" / "best.ckpt") == 8);
  CHECK(ckpt_step_of(copy / "checkpoints" / "last.ckpt") == 20);
  CHECK_FALSE(fs::equivalent(copy / "checkpoints" / "best.ckpt", ck2 / "best.ckpt"));
}

TEST_CASE("resume auto from a cp -r copy continues from last.ckpt and keeps the earlier best",
          "[stages][trainer][checkpoint][best]") {
  const auto dir = limoe::test::scratch_dir("best_resume_a");
  auto cfg = limoe::test::tiny_engine_config(4, 5, 0);
  cfg.train.checkpoint.every = 8;
  const std::map<int64_t, double> seq{{4, 10.0}, {8, 40.0}, {12, 20.0}, {16, 30.0}, {20, 39.0}};
  {
    limoe::test::TinyTask task(16, 0.0);
    Trainer t(task, cfg, limoe::test::quiet_tiny_run(dir));
    t.add_hook(fed_hook(t, seq));
    t.add_hook(std::make_shared<StopAfterStep>(10));  // interrupted after step 10: last.ckpt = step 10
    t.train();
  }
  const fs::path copy = limoe::test::scratch_dir("best_resume_b");
  fs::remove_all(copy);
  const std::string cmd = "cp -r '" + dir.string() + "' '" + copy.string() + "'";
  REQUIRE(std::system(cmd.c_str()) == 0);
  REQUIRE(ckpt_step_of(copy / "checkpoints" / "last.ckpt") == 10);
  REQUIRE(ckpt_step_of(copy / "checkpoints" / "best.ckpt") == 8);

  limoe::test::TinyTask task(16, 0.0);
  auto opts = limoe::test::quiet_tiny_run(copy);
  opts.resume = "auto";
  Trainer t(task, cfg, opts);
  auto best = fed_hook(t, seq);
  t.add_hook(best);
  t.train();
  CHECK(t.start_step() == 10);
  CHECK(t.step() == 20);
  // 20 and 30 and 39 after the resume never beat the 40 of step 8 (read back from best.json).
  CHECK(best->best_step() == 8);
  CHECK(ckpt_step_of(copy / "checkpoints" / "best.ckpt") == 8);
  CHECK(ckpt_step_of(copy / "checkpoints" / "last.ckpt") == 20);
}

// Linear probing and fine-tuning: only the head's parameters change in a probe (backbone weights
// and BN buffers bitwise equal, with and without the feature cache), everything trains in a
// fine-tune, the evaluation's mIoU/accuracy against counts made here, and config errors.
#include <ATen/ATen.h>

#include <filesystem>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"
#include "stages/engine/checkpoint.h"
#include "stages/probe/segmentation_task.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::SegmentationConfig;
using limoe::stages::SegmentationMode;
using limoe::stages::SegmentationTask;

nlohmann::json seg_json(const fs::path& train, const fs::path& val, const std::string& net, const std::string& section,
                        bool cache) {
  nlohmann::json backbone = limoe::test::tiny_backbone(net + "-tiny");
  if (net == "frnet") backbone["num_classes"] = 0;
  nlohmann::json j = {{"model", {{"backbone", backbone}}},
                      {"data", {{"train", {{"root", train.string()}, {"label_map", "synthetic"}}},
                                {"val", {{"root", val.string()}, {"label_map", "synthetic"}, {"max_scans", 1}}}}},
                      {"train", {{"max_steps", 3}, {"batch_size", 2}, {"num_workers", 1}, {"seed", 1}, {"log_every", 1},
                                 {"checkpoint", {{"every", 0}, {"at_end", false}}}}},
                      {"optimizer", {{"lr", 0.01}}},
                      {"scheduler", {{"type", "constant"}}}};
  j[section] = {{"loss", {{"ce", 1.0}, {"lovasz", 2.0}}}};
  if (section == "probe") j[section]["cache_features"] = cache;
  return j;
}

struct Run {
  std::shared_ptr<limoe::stages::SegmentationModelImpl> model;
  limoe::stages::StateDict before, after;
  std::map<int64_t, double> losses;
  nlohmann::json eval;
};

Run run(const nlohmann::json& j, SegmentationMode mode, const std::string& name) {
  limoe::config::ConfigObject root(j, "", "test");
  auto engine = limoe::stages::EngineConfig::read(root);
  auto cfg = SegmentationConfig::read(root, mode);
  root.finish();
  SegmentationTask task(cfg);
  const auto dir = limoe::test::scratch_dir(name);
  limoe::stages::Trainer t(task, engine, limoe::test::quiet_run(dir, j));
  // Snapshot the weights right after setup: the first hook call sees the initial model.
  struct Snap : limoe::stages::Hook {
    limoe::stages::StateDict s;
    void before_train(limoe::stages::Trainer& tr) override { s = limoe::stages::module_state(tr.model()); }
  };
  auto snap = std::make_shared<Snap>();
  auto rec = std::make_shared<limoe::test::LossRecorder>();
  auto eval = std::make_shared<limoe::stages::SegmentationEvalHook>(task);
  t.add_hook(snap);
  t.add_hook(rec);
  t.add_hook(eval);
  t.train();
  Run r;
  r.model = std::dynamic_pointer_cast<limoe::stages::SegmentationModelImpl>(t.model_ptr());
  r.before = snap->s;
  r.after = limoe::stages::module_state(t.model());
  r.losses = rec->loss;
  r.eval = eval->last();
  CHECK(fs::exists(dir / "eval.json"));
  return r;
}

}  // namespace

TEST_CASE("probe: only the linear head changes (weights and BN buffers of the backbone stay bitwise)",
          "[stages][probe]") {
  const fs::path train = limoe::test::synthetic_dataset(4, 5);
  const fs::path val = limoe::test::synthetic_dataset(2, 9);
  for (const bool cache : {false, true}) {
    DYNAMIC_SECTION("cache_features " << cache) {
      const Run r = run(seg_json(train, val, "minkunet34", "probe", cache), SegmentationMode::kLinearProbe,
                        cache ? "probe_cached" : "probe_plain");
      REQUIRE(r.losses.size() == 3);
      for (const auto& [s, l] : r.losses) CHECK(std::isfinite(l));
      REQUIRE(r.before.size() == r.after.size());
      int64_t head_changed = 0;
      for (size_t i = 0; i < r.before.size(); ++i) {
        const auto& [name, t0] = r.before[i];
        REQUIRE(r.after[i].first == name);
        const bool same = at::equal(t0, r.after[i].second);
        if (name.rfind("head.", 0) == 0) {
          CHECK_FALSE(same);
          ++head_changed;
        } else {
          INFO(name);
          CHECK(same);  // includes BN running_mean / running_var: eval mode
        }
      }
      CHECK(head_changed == 2);
      REQUIRE(r.eval.contains("miou"));
      CHECK(r.eval["miou"].get<double>() >= 0);
      CHECK(r.eval["mode"] == "probe");
    }
  }
}

TEST_CASE("finetune: the backbone trains too; probe configs are rejected", "[stages][probe]") {
  const fs::path train = limoe::test::synthetic_dataset(4, 5);
  const fs::path val = limoe::test::synthetic_dataset(2, 9);
  nlohmann::json fj = seg_json(train, val, "spvcnn34", "finetune", false);
  fj["train"]["max_steps"] = 2;
  const Run r = run(fj, SegmentationMode::kFinetune, "finetune");
  int64_t changed = 0;
  for (size_t i = 0; i < r.before.size(); ++i)
    if (r.before[i].first.rfind("backbone.", 0) == 0 && !at::equal(r.before[i].second, r.after[i].second)) ++changed;
  CHECK(changed > 10);

  nlohmann::json j = seg_json(train, val, "minkunet34", "probe", false);
  limoe::config::ConfigObject root(j, "", "ft.json");
  limoe::stages::EngineConfig::read(root);
  CHECK_THROWS_WITH(SegmentationConfig::read(root, SegmentationMode::kFinetune),
                    Catch::Contains("ft.json: probe: belongs to `limoe_train probe`"));
}

TEST_CASE("probe evaluation: mIoU and accuracy equal counts made from the predictions", "[stages][probe]") {
  const fs::path train = limoe::test::synthetic_dataset(4, 5);
  const fs::path val = limoe::test::synthetic_dataset(2, 9);
  nlohmann::json j = seg_json(train, val, "minkunet34", "probe", false);
  limoe::config::ConfigObject root(j, "", "test");
  limoe::stages::EngineConfig::read(root);
  SegmentationTask task(SegmentationConfig::read(root, SegmentationMode::kLinearProbe));
  torch::manual_seed(0);
  auto model = std::dynamic_pointer_cast<limoe::stages::SegmentationModelImpl>(task.build_model());
  const auto e = task.evaluate(*model, *task.val_data());
  // Independent count: one scan, predictions by hand.
  torch::NoGradGuard ng;
  model->eval();
  limoe::data::Scan scan = task.val_data()->get(0);
  const auto batch = limoe::data::collate({scan});
  const auto pred = model->head->forward(model->point_features(batch)).argmax(1);
  const int64_t C = task.num_classes();
  const auto valid = batch.labels != C;
  const double acc = (pred.masked_select(valid) == batch.labels.masked_select(valid)).sum().item<double>() /
                     valid.sum().item<double>();
  CHECK(e.confusion.accuracy() == Approx(acc).epsilon(1e-12));
  double iou_sum = 0;
  int present = 0;
  for (int64_t c = 0; c < C; ++c) {
    const auto p = (pred == c).logical_and(valid), t = batch.labels == c;
    const double inter = p.logical_and(t).sum().item<double>(), uni = p.logical_or(t).sum().item<double>();
    if (uni > 0) {
      iou_sum += inter / uni;
      ++present;
    }
  }
  CHECK(e.confusion.miou() == Approx(iou_sum / present).epsilon(1e-12));
  CHECK(e.scans == 1);
}

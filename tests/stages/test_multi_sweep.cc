// Multi-sweep input of the downstream stages (data.<part>.sweeps): the in_channels check, the
// stages that refuse it, a DataSource's [M, 5] scans, and a fine-tune step + evaluation whose
// metric counts the key frame's points only (against the scans' own counts).
#include <ATen/ATen.h>

#include <filesystem>

#include "limoe/data/dataset.h"
#include "stages/common/dataset_config.h"
#include "stages/pretrain/pretrain_task.h"
#include "stages/probe/segmentation_task.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"
#include "tests/support/small_world.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
namespace fs = std::filesystem;

// Two key frames of one scene, two sweeps before the second (the first starts the scene).
fs::path sweep_dataset() {
  static const fs::path root = [] {
    return limoe::test::SmallWorld("nuscenes-like", 8)
        .azimuth_steps(120)
        .scans_per_scene(2)
        .sweeps(2)
        .write_nuscenes(limoe::test::scratch_dir("multi_sweep_nuscenes"), 2);
  }();
  return root;
}

nlohmann::json sweep_finetune_config(int64_t sweeps, int64_t in_channels) {
  nlohmann::json data = {{"root", sweep_dataset().string()}, {"label_map", "synthetic"}, {"cameras", {"none"}},
                         {"load_images", false}, {"sweeps", sweeps}};
  nlohmann::json j = {{"model", {{"backbone", limoe::test::tiny_backbone("minkunet34-tiny", {{"in_channels", in_channels}})}}},
                      {"data", {{"train", data}, {"val", data}}},
                      {"finetune", {{"loss", {{"ce", 1.0}, {"lovasz", 0.0}}}}},
                      {"augment", limoe::test::no_augment()}};
  return limoe::test::with_engine(j, 1, 0.01);
}

limoe::stages::SegmentationConfig read_finetune(const nlohmann::json& j) {
  limoe::config::ConfigObject root(j, "", "test.json");
  limoe::stages::EngineConfig::read(root);
  auto c = limoe::stages::SegmentationConfig::read(root, limoe::stages::SegmentationMode::kFinetune);
  root.finish();
  return c;
}

}  // namespace

TEST_CASE("data.sweeps: in_channels must match, stage 1 refuses it", "[stages][sweeps]") {
  CHECK_NOTHROW(read_finetune(sweep_finetune_config(2, 5)));
  CHECK_NOTHROW(read_finetune(sweep_finetune_config(0, 4)));
  CHECK_THROWS_WITH(read_finetune(sweep_finetune_config(10, 4)),
                    Catch::Contains("model.backbone.in_channels is 4") && Catch::Contains("data.train.sweeps = 10") &&
                        Catch::Contains("set model.backbone.in_channels to 5"));
  CHECK_THROWS_WITH(read_finetune(sweep_finetune_config(0, 5)), Catch::Contains("gives 4 point columns"));
  nlohmann::json bad = sweep_finetune_config(2, 5);
  bad["data"]["train"]["sweeps"] = 31;
  CHECK_THROWS_WITH(read_finetune(bad), Catch::Contains("data.train.sweeps") && Catch::Contains("[0, 30]"));
  nlohmann::json s1 = {{"model", {{"backbone", limoe::test::tiny_backbone("minkunet34-tiny")},
                                  {"image_encoder", limoe::test::tiny_image_encoder()}}},
                       {"data", {{"train", {{"root", sweep_dataset().string()}, {"sweeps", 3}}}}}};
  CHECK_THROWS_WITH(limoe::test::read_stage_config<limoe::stages::PretrainConfig>(s1),
                    Catch::Contains("data.train.sweeps") && Catch::Contains("stage 1"));
}

TEST_CASE("DataSource with sweeps: [M, 5] scans, a fine-tune step, key-frame-only metric", "[stages][sweeps]") {
  const auto cfg = read_finetune(sweep_finetune_config(2, 5));
  const limoe::stages::DataSource src(cfg.train_data);
  limoe::data::DatasetSpec spec;
  spec.root = sweep_dataset().string();
  spec.label_map = "synthetic";
  spec.cameras = {"none"};
  spec.load_images = false;
  const auto plain = limoe::data::open_dataset(spec);
  REQUIRE(src.size() == 2);
  int64_t key_labelled = 0;
  const int64_t ignore = plain->label_map().num_classes();
  for (int64_t i = 0; i < 2; ++i) {
    const limoe::data::Scan s = src.get(i);
    const limoe::data::Scan k = plain->get(src.row(i));
    CHECK(s.points.size(1) == 5);
    // Scan 0 starts the scene (no sweeps); scan 1 has its two sweeps plus key frame 0 behind them,
    // capped at 2.
    const limoe::data::MultiSweep m = plain->sweeps(src.row(i), 2);
    CHECK(s.num_points() == m.points.size(0));
    CHECK((s.num_points() > k.num_points()) == (i == 1));
    CHECK(s.labels.ne(ignore).sum().item<int64_t>() == k.labels.ne(ignore).sum().item<int64_t>());
    key_labelled += k.labels.ne(ignore).sum().item<int64_t>();
  }
  limoe::stages::SegmentationTask task(cfg);
  const fs::path dir = limoe::test::scratch_dir("multi_sweep_finetune");
  fs::remove_all(dir);
  const nlohmann::json j = sweep_finetune_config(2, 5);
  limoe::config::ConfigObject root(j, "", "test.json");
  const auto engine = limoe::stages::EngineConfig::read(root);
  limoe::stages::Trainer t(task, engine, limoe::test::quiet_run(dir, j));
  t.train();
  auto* model = dynamic_cast<limoe::stages::SegmentationModelImpl*>(&t.model());
  REQUIRE(model);
  const limoe::stages::SegmentationEval e = task.evaluate(*model, *task.val_data());
  CHECK(e.scans == 2);
  int64_t counted = 0;
  for (int64_t a = 0; a < e.confusion.num_classes(); ++a)
    for (int64_t b = 0; b < e.confusion.num_classes(); ++b) counted += e.confusion.count(a, b);
  CHECK(counted == key_labelled);
}

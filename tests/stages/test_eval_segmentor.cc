// load_segmentor: probe, finetune and SMS checkpoints trained a few steps on the synthetic world
// load back with the stage told from the config and give the in-memory model's logits exactly;
// missing, truncated, corrupt and non-segmentor checkpoints are errors naming the file.
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"
#include "stages/engine/checkpoint.h"
#include "stages/eval/evaluate.h"
#include "stages/eval/segmentor.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::load_segmentor;

nlohmann::json seg_config(const std::string& backbone, const std::string& section) {
  nlohmann::json b = limoe::test::tiny_backbone(backbone + "-tiny");
  if (backbone == "frnet") {
    b["num_classes"] = 0;
    b["range"] = {{"height", 32}, {"width", 120}};
  }
  nlohmann::json data = {{"root", limoe::test::mixture_dataset().string()},
                         {"label_map", "synthetic"},
                         {"max_scans", 2},
                         {"cameras", {"none"}}};
  nlohmann::json j = {{"model", {{"backbone", b}}}, {"data", {{"train", data}}}};
  if (!section.empty()) j[section] = {{"loss", {{"ce", 1.0}, {"lovasz", 0.0}}}};
  j["augment"] = limoe::test::no_augment();
  return limoe::test::with_engine(j, 2, 0.01);
}

limoe::data::Batch first_batch() {
  limoe::stages::DataSourceConfig c;
  c.spec.root = limoe::test::mixture_dataset().string();
  c.spec.label_map = "synthetic";
  c.spec.cameras = {"none"};
  limoe::stages::DataSource src(c);
  return limoe::data::collate({src.get(0), src.get(1)});
}

double max_abs_diff(const at::Tensor& a, const at::Tensor& b) {
  REQUIRE(a.sizes() == b.sizes());
  return (a - b).abs().max().item<double>();
}

// Trains a segmentation run and returns (in-memory model, checkpoint path).
std::pair<std::shared_ptr<limoe::stages::SegmentationModelImpl>, std::string> train_segmentation(
    const nlohmann::json& j, limoe::stages::SegmentationMode mode, const std::string& name) {
  limoe::config::ConfigObject root(j, "", "test");
  auto engine = limoe::stages::EngineConfig::read(root);
  auto cfg = limoe::stages::SegmentationConfig::read(root, mode);
  root.finish();
  limoe::stages::SegmentationTask task(cfg);
  const fs::path dir = limoe::test::scratch_dir(name);
  limoe::stages::Trainer t(task, engine, limoe::test::quiet_run(dir, j));
  t.train();
  return {std::dynamic_pointer_cast<limoe::stages::SegmentationModelImpl>(t.model_ptr()),
          (dir / "checkpoints" / "last.ckpt").string()};
}

std::string copy_of(const std::string& path, const std::string& name) {
  const fs::path out = limoe::test::scratch_dir(name) / "copy.ckpt";
  fs::copy_file(path, out);
  return out.string();
}

}  // namespace

TEST_CASE("load_segmentor: probe and finetune checkpoints give the in-memory model's logits", "[stages][eval]") {
  const limoe::data::Batch batch = first_batch();
  const auto input = limoe::backbones::BackboneInput::from_batch(batch);
  struct Case {
    std::string backbone, section, stage;
    limoe::stages::SegmentationMode mode;
  };
  for (const Case& c : {Case{"minkunet34", "probe", "probe", limoe::stages::SegmentationMode::kLinearProbe},
                        Case{"frnet", "finetune", "finetune", limoe::stages::SegmentationMode::kFinetune},
                        // No section at all: a probe is told by its optimizer holding only the head.
                        Case{"spvcnn34", "", "probe", limoe::stages::SegmentationMode::kLinearProbe}}) {
    DYNAMIC_SECTION(c.backbone << " " << c.stage) {
      auto [model, ckpt] = train_segmentation(seg_config(c.backbone, c.section), c.mode, "seg_" + c.backbone);
      REQUIRE(fs::exists(ckpt));
      const auto s = load_segmentor(ckpt);
      CHECK(s.stage == c.stage);
      CHECK(s.step == 2);
      CHECK(s.num_classes == model->head->weight.size(0));
      REQUIRE(s.label_map);
      CHECK(s.class_names == s.label_map->class_names);
      CHECK(s.net_names == std::vector<std::string>{c.backbone});
      REQUIRE(std::dynamic_pointer_cast<limoe::stages::SegmentationModelImpl>(s.model));
      CHECK_FALSE(s.model->is_training());
      torch::NoGradGuard ng;
      model->eval();
      const at::Tensor ref = model->head->forward(model->point_features(batch));
      const at::Tensor got = s.logits(input);
      CHECK(got.size(0) == batch.num_points());
      CHECK(max_abs_diff(got, ref) == 0.0);
      // A work folder stands for its checkpoints/last.ckpt.
      const auto again = load_segmentor(fs::path(ckpt).parent_path().parent_path().string());
      CHECK(max_abs_diff(again.logits(input), ref) == 0.0);
    }
  }
}

TEST_CASE("load_segmentor: an SMS checkpoint gives the fused logits of the in-memory model", "[stages][eval]") {
  const nlohmann::json j = limoe::test::with_engine(limoe::test::tiny_sms_config({"range", "voxel"}), 2, 0.01);
  limoe::config::ConfigObject root(j, "", "test");
  auto engine = limoe::stages::EngineConfig::read(root);
  auto cfg = limoe::stages::SmsConfig::read(root);
  root.finish();
  limoe::stages::SmsTask task(cfg);
  const fs::path dir = limoe::test::scratch_dir("sms_segmentor");
  limoe::stages::Trainer t(task, engine, limoe::test::quiet_run(dir, j));
  t.train();
  auto model = std::dynamic_pointer_cast<limoe::stages::SmsModelImpl>(t.model_ptr());
  REQUIRE(model);

  const auto s = load_segmentor((dir / "checkpoints" / "last.ckpt").string());
  CHECK(s.stage == "sms");
  CHECK(s.net_names == std::vector<std::string>{"range", "voxel"});
  CHECK(s.num_classes == task.num_classes());
  CHECK(s.class_names == task.class_names());
  REQUIRE(std::dynamic_pointer_cast<limoe::stages::SmsModelImpl>(s.model));
  const limoe::data::Batch batch = first_batch();
  torch::NoGradGuard ng;
  model->eval();
  const at::Tensor ref = task.forward(*model, batch).mix.fused;
  const at::Tensor got = s.logits(limoe::backbones::BackboneInput::from_batch(batch));
  CHECK(max_abs_diff(got, ref) == 0.0);
  // Eval mode: no noise, so two calls agree bitwise.
  CHECK(at::equal(got, s.logits(limoe::backbones::BackboneInput::from_batch(batch))));
  // Per-net logits, then the fused ones.
  REQUIRE(s.all_logits);
  const auto all = s.all_logits(limoe::backbones::BackboneInput::from_batch(batch));
  REQUIRE(all.size() == 3);
  CHECK(at::equal(all[2], got));
  const auto f = task.forward(*model, batch);
  CHECK(max_abs_diff(all[0], f.point_logits[0]) == 0.0);
  CHECK(max_abs_diff(all[1], f.point_logits[1]) == 0.0);
  // The eval runner's fused and per-net counts equal the SMS stage's own evaluation of its val data.
  limoe::stages::EvalData d;
  d.spec = task.val_data()->config().spec;
  d.max_scans = task.val_data()->size();
  const auto r = limoe::stages::evaluate_segmentor(s, d);
  const auto e = task.evaluate(*model, *task.val_data());
  CHECK(r.confusion.counts() == e.fused.counts());
  REQUIRE(r.nets.size() == 2);
  CHECK(r.nets[0].first == "range");
  CHECK(r.nets[0].second.counts() == e.nets[0].counts());
  CHECK(r.nets[1].second.counts() == e.nets[1].counts());
  CHECK(r.to_json()["nets"].contains("voxel"));
}

TEST_CASE("load_segmentor: missing, truncated, corrupt and non-segmentor checkpoints name the file",
          "[stages][eval]") {
  const fs::path scratch = limoe::test::scratch_dir("segmentor_errors");
  const std::string missing = (scratch / "nope.ckpt").string();
  CHECK_THROWS_WITH(load_segmentor(missing), Catch::Contains(missing) && Catch::Contains("not found"));
  CHECK_THROWS_WITH(load_segmentor(scratch.string()), Catch::Contains("checkpoints/last.ckpt"));

  // A real checkpoint, then damaged copies of it.
  auto [model, ckpt] = train_segmentation(seg_config("minkunet34", "probe"), limoe::stages::SegmentationMode::kLinearProbe,
                                          "segmentor_errors_run");
  const std::string truncated = copy_of(ckpt, "segmentor_truncated");
  fs::resize_file(truncated, fs::file_size(truncated) / 2);
  CHECK_THROWS_WITH(load_segmentor(truncated), Catch::Contains(truncated));
  const std::string corrupt = copy_of(ckpt, "segmentor_corrupt");
  {
    std::fstream f(corrupt, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(corrupt) / 2));
    const char junk[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    f.write(junk, sizeof junk);
  }
  CHECK_THROWS_WITH(load_segmentor(corrupt), Catch::Contains(corrupt));
  const std::string text = (scratch / "text.ckpt").string();
  std::ofstream(text) << "not a checkpoint";
  CHECK_THROWS_WITH(load_segmentor(text), Catch::Contains(text));

  // Stage-1 / CML checkpoints have no classes.
  limoe::stages::Checkpoint c;
  c.config = nlohmann::json({{"model", {{"experts", nlohmann::json::object()}}}, {"cml", nlohmann::json::object()}}).dump();
  const std::string cml = (scratch / "cml.ckpt").string();
  limoe::stages::save_checkpoint(cml, c);
  CHECK_THROWS_WITH(load_segmentor(cml), Catch::Contains(cml) && Catch::Contains("cml checkpoint"));

  // Weights that do not fit the stored config: the head of another class count.
  limoe::stages::Checkpoint good = limoe::stages::load_checkpoint(ckpt);
  nlohmann::json cfg = nlohmann::json::parse(good.config);
  cfg["model"]["num_classes"] = 3;
  good.config = cfg.dump();
  const std::string mismatch = (scratch / "mismatch.ckpt").string();
  limoe::stages::save_checkpoint(mismatch, good);
  CHECK_THROWS_WITH(load_segmentor(mismatch), Catch::Contains(mismatch) && Catch::Contains("num_classes is 3"));
  // A config key the stage does not know.
  cfg = nlohmann::json::parse(limoe::stages::load_checkpoint(ckpt).config);
  cfg["model"]["backbone"]["no_such_key"] = 1;
  good.config = cfg.dump();
  const std::string badkey = (scratch / "badkey.ckpt").string();
  limoe::stages::save_checkpoint(badkey, good);
  CHECK_THROWS_WITH(load_segmentor(badkey), Catch::Contains("no_such_key"));
}

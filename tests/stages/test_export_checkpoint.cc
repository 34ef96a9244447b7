// export_model from real checkpoints: an SMS run (range + voxel + point) and a probe run, each
// trained two steps on the synthetic world, exported and reloaded with torch::jit::load, give
// load_segmentor's logits on every scan (one scan per call); bad checkpoints name the file.
#include <torch/script.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include "limoe/config/config.h"
#include "stages/eval/segmentor.h"
#include "stages/export/export_model.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
namespace st = limoe::stages;

// Exports `ckpt`, reloads the file and compares it with load_segmentor on each scan of the data.
void check_exported(const std::string& ckpt, const fs::path& dir, const std::string& stage) {
  const std::string out = (dir / "export" / "model.pt").string();
  const nlohmann::json meta = st::export_model(ckpt, out);
  CHECK(meta["stage"] == stage);
  const st::LoadedSegmentor seg = st::load_segmentor(ckpt);
  CHECK(meta["num_classes"] == seg.num_classes);
  CHECK(meta["class_names"] == nlohmann::json(seg.class_names));
  CHECK(meta["config"] == seg.config);
  torch::jit::Module m = torch::jit::load(out);
  st::DataSourceConfig c;
  c.spec.root = limoe::test::mixture_dataset().string();
  c.spec.label_map = "synthetic";
  c.spec.cameras = {"none"};
  st::DataSource src(c);
  torch::NoGradGuard no_grad;
  for (int64_t i = 0; i < 2; ++i) {
    const limoe::data::Batch one = limoe::data::collate({src.get(i)});
    const at::Tensor ref = seg.logits(limoe::backbones::BackboneInput::from_batch(one));
    const at::Tensor got = m.forward({one.points}).toTensor();
    REQUIRE(got.sizes() == ref.sizes());
    CHECK((got - ref).abs().max().item<double>() <= 1e-4);
  }
}

// Trains a `Task` on config `j` (its engine keys first, then read_stage(root)) in a fresh scratch
// folder `name` and returns that folder.
template <typename Task, typename ReadStage>
fs::path trained_run(const nlohmann::json& j, const std::string& name, ReadStage read_stage) {
  limoe::config::ConfigObject root(j, "", "test");
  auto engine = st::EngineConfig::read(root);
  auto cfg = read_stage(root);
  root.finish();
  Task task(cfg);
  const fs::path dir = limoe::test::scratch_dir(name);
  st::Trainer t(task, engine, limoe::test::quiet_run(dir, j));
  t.train();
  return dir;
}

}  // namespace

TEST_CASE("export_model: an SMS checkpoint exports to the fused logits of load_segmentor", "[export][checkpoint]") {
  const nlohmann::json j = limoe::test::with_engine(limoe::test::tiny_sms_config({"range", "voxel", "point"}), 2, 0.01);
  const fs::path dir =
      trained_run<st::SmsTask>(j, "export_sms_ckpt", [](limoe::config::ConfigObject& r) { return st::SmsConfig::read(r); });
  check_exported((dir / "checkpoints" / "last.ckpt").string(), dir, "sms");
}

TEST_CASE("export_model: a probe checkpoint exports to its head's logits", "[export][checkpoint]") {
  nlohmann::json data = {{"root", limoe::test::mixture_dataset().string()},
                         {"label_map", "synthetic"},
                         {"max_scans", 2},
                         {"cameras", {"none"}}};
  nlohmann::json j = {{"model", {{"backbone", limoe::test::tiny_backbone("spvcnn34-tiny")}}},
                      {"data", {{"train", data}}},
                      {"probe", {{"loss", {{"ce", 1.0}, {"lovasz", 0.0}}}}},
                      {"augment", limoe::test::no_augment()}};
  j = limoe::test::with_engine(j, 2, 0.01);
  const fs::path dir = trained_run<st::SegmentationTask>(j, "export_probe_ckpt", [](limoe::config::ConfigObject& r) {
    return st::SegmentationConfig::read(r, st::SegmentationMode::kLinearProbe);
  });
  check_exported((dir / "checkpoints" / "last.ckpt").string(), dir, "probe");
}

TEST_CASE("export_model: missing and corrupt checkpoints are errors naming the file", "[export][checkpoint]") {
  const fs::path dir = limoe::test::scratch_dir("export_bad_ckpt");
  const std::string missing = (dir / "nope.ckpt").string();
  CHECK_THROWS_WITH(st::export_model(missing, (dir / "a.pt").string()), Catch::Contains(missing));
  const std::string corrupt = (dir / "corrupt.ckpt").string();
  std::ofstream(corrupt) << "not a checkpoint";
  CHECK_THROWS_WITH(st::export_model(corrupt, (dir / "b.pt").string()), Catch::Contains(corrupt));
  CHECK_FALSE(fs::exists(dir / "a.pt"));
  CHECK_FALSE(fs::exists(dir / "b.pt"));
}

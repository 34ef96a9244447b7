// The shared trained probe of the evaluation tests.
#include "tests/stages/eval_fixtures.h"

#include <filesystem>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"
#include "stages/probe/segmentation_task.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

namespace limoe::test {

const stages::LoadedSegmentor& tiny_probe_on_mixture() {
  static const limoe::stages::LoadedSegmentor model = [] {
    nlohmann::json j = {{"model", {{"backbone", limoe::test::tiny_backbone("minkunet34-tiny")}}},
                        {"data", {{"train", {{"root", limoe::test::mixture_dataset().string()},
                                             {"label_map", "synthetic"},
                                             {"cameras", {"none"}}}}}},
                        {"probe", {{"loss", {{"ce", 1.0}, {"lovasz", 0.0}}}}},
                        {"augment", limoe::test::no_augment()}};
    j = limoe::test::with_engine(j, 2, 0.05);
    limoe::config::ConfigObject root(j, "", "test");
    auto engine = limoe::stages::EngineConfig::read(root);
    auto cfg = limoe::stages::SegmentationConfig::read(root, limoe::stages::SegmentationMode::kLinearProbe);
    root.finish();
    limoe::stages::SegmentationTask task(cfg);
    const std::filesystem::path dir = limoe::test::scratch_dir("eval_runner_probe");
    limoe::stages::Trainer t(task, engine, limoe::test::quiet_run(dir, j));
    t.train();
    return limoe::stages::load_segmentor(dir.string());
  }();
  return model;
}

}  // namespace limoe::test

// Every JSON config shipped in configs/ resolves (its _base_ chain included) and is read strictly
// by the reader of the stage its file name starts with (stages/registry.h), so a config that no
// test trains with still cannot rot; every base model config builds its net.
#include <torch/torch.h>

#include <filesystem>
#include <string>
#include <vector>

#include "backbones/registry.h"
#include "limoe/config/config.h"
#include "stages/cml/cml_task.h"
#include "stages/engine/trainer.h"
#include "stages/pretrain/pretrain_task.h"
#include "stages/pretrain_2d/pretrain_2d_task.h"
#include "stages/probe/segmentation_task.h"
#include "stages/registry.h"
#include "stages/sms/sms_task.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
namespace fs = std::filesystem;
namespace st = limoe::stages;

// The stage of a top-level config: the longest registered stage name its file name starts with
// ("pretrain-2d_..." before "pretrain_...").
std::string stage_of(const std::string& file) {
  std::string best;
  for (const auto& s : st::registered_stages())
    if (file.rfind(s.name + "_", 0) == 0 && s.name.size() > best.size()) best = s.name;
  return best;
}

void read_strictly(const std::string& stage, const nlohmann::json& cfg, const std::string& path) {
  limoe::config::ConfigObject root(cfg, "", path);
  st::EngineConfig::read(root);
  if (stage == "pretrain") st::PretrainConfig::read(root);
  else if (stage == "pretrain-2d") st::Pretrain2dConfig::read(root);
  else if (stage == "probe") st::SegmentationConfig::read(root, st::SegmentationMode::kLinearProbe);
  else if (stage == "finetune") st::SegmentationConfig::read(root, st::SegmentationMode::kFinetune);
  else if (stage == "cml") st::CmlConfig::read(root);
  else if (stage == "sms") st::SmsConfig::read(root);
  root.finish();
}

}  // namespace

TEST_CASE("every top-level config resolves and its stage reads it strictly", "[configs]") {
  int checked = 0;
  for (const auto& e : fs::directory_iterator(limoe::test::source_path("configs"))) {
    if (!e.is_regular_file() || e.path().extension() != ".json") continue;
    const std::string file = e.path().filename().string();
    INFO(file);
    const std::string stage = stage_of(file);
    REQUIRE(!stage.empty());  // every top-level config is named {stage}_...
    const nlohmann::json cfg = limoe::config::resolve_config(e.path().string(), {});
    CHECK_NOTHROW(read_strictly(stage, cfg, e.path().string()));
    ++checked;
  }
  CHECK(checked >= 50);
}

TEST_CASE("every base model config builds its net", "[configs]") {
  int built = 0;
  for (const char* sub : {"configs/_base_/models", "configs/_base_/models/upstream"}) {
    for (const auto& e : fs::directory_iterator(limoe::test::source_path(sub))) {
      if (!e.is_regular_file() || e.path().extension() != ".json") continue;
      INFO(e.path().string());
      const nlohmann::json cfg = limoe::config::resolve_config(e.path().string(), {});
      REQUIRE(cfg.contains("model"));
      REQUIRE(cfg["model"].contains("backbone"));
      CHECK_NOTHROW(limoe::backbones::build_backbone(cfg["model"]["backbone"], "model.backbone"));
      ++built;
    }
  }
  CHECK(built >= 15);
}

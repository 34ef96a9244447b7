// Paper-size parameter counts (docs/architecture.md section 6, per component from docs/upstream.md), the
// registry and the strict config readers. No forward pass here.
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <tuple>

#include "backbones/frnet.h"
#include "backbones/minkunet.h"
#include "backbones/registry.h"
#include "backbones/spvcnn.h"
#include "limoe/config/config.h"
#include "tests/backbones/test_scene.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;

namespace {

int64_t count_child(const torch::nn::Module& m, const std::string& name) {
  for (const auto& item : m.named_children())
    if (item.key() == name) return bb::count_parameters(*item.value());
  FAIL("no child module " << name);
  return -1;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("MinkUNet-34 from its base config has the paper's parameter count", "[backbones][params]") {
  auto net = bb::build_backbone(limoe::test::base_backbone_config("minkunet34.json"));
  REQUIRE(net->type_name() == "minkunet34");
  CHECK(bb::count_parameters(*net) == 37873280);
  CHECK(count_child(*net, "stem") == 31232);
  CHECK(count_child(*net, "encoder") == 24619392);
  CHECK(count_child(*net, "decoder") == 13222656);
  CHECK(net->feature_dim() == 96);
  // A 17-class linear head adds 96 * 17 + 17.
  auto j = limoe::test::base_backbone_config("minkunet34.json");
  j["num_classes"] = 17;
  CHECK(bb::count_parameters(*bb::build_backbone(j)) == 37873280 + 96 * 17 + 17);
}

TEST_CASE("SPVCNN from its base config has the paper's parameter count", "[backbones][params]") {
  auto net = bb::build_backbone(limoe::test::base_backbone_config("spvcnn34.json"));
  REQUIRE(net->type_name() == "spvcnn34");
  CHECK(bb::count_parameters(*net) == 37927968);
  CHECK(count_child(*net, "point_transforms") == 54688);
  CHECK(count_child(*net, "stem") + count_child(*net, "encoder") + count_child(*net, "decoder") ==
        37873280);
  CHECK(net->feature_dim() == 96);
}

TEST_CASE("FRNet from its base config has the paper's parameter count", "[backbones][params]") {
  auto net = bb::build_backbone(limoe::test::base_backbone_config("frnet.json"));
  REQUIRE(net->type_name() == "frnet");
  CHECK(bb::count_parameters(*net) == 10027829);
  // docs/upstream.md section 2.8, component by component.
  CHECK(count_child(*net, "pre_norm") + count_child(*net, "encoder_mlp") +
            count_child(*net, "compression") == 112288);
  CHECK(count_child(*net, "stem") == 231040);
  CHECK(count_child(*net, "point_stem") + count_child(*net, "fusion_stem") == 344576);
  CHECK(count_child(*net, "stages") == 4776704);
  CHECK(count_child(*net, "point_fusion") == 132096);
  CHECK(count_child(*net, "pixel_fusion") == 1180672);
  CHECK(count_child(*net, "attention") == 1181696);
  CHECK(count_child(*net, "fuse_layers") == 1770240);
  CHECK(count_child(*net, "point_fuse_layers") == 197376);
  CHECK(count_child(*net, "decode_head") == 92369);
  CHECK(count_child(*net, "frustum_heads") == 8772);
  CHECK(net->feature_dim() == 128);

  // SemanticKITTI heads (20 classes incl. ignore): 10,029,572.
  auto kitti = limoe::config::load_config(
      limoe::test::source_path("configs/_base_/models/frnet_semantickitti.json").string());
  auto k = bb::build_backbone(kitti);
  CHECK(bb::count_parameters(*k) == 10029572);
  auto* f = dynamic_cast<bb::FRNetImpl*>(k.get());
  REQUIRE(f != nullptr);
  CHECK(f->options.range().height == 64);
  CHECK(f->options.range().width == 512);
  CHECK(f->options.range().fov_up == 3.0);
  CHECK(f->options.range().fov_down == -25.0);
}

TEST_CASE("width and block counts give tiny nets", "[backbones][params]") {
  auto j = limoe::test::base_backbone_config("minkunet34.json");
  j["width"] = 0.25;
  j["encoder_blocks"] = {1, 1, 1, 1};
  j["decoder_blocks"] = {1, 1, 1, 1};
  auto net = bb::build_backbone(j);
  CHECK(net->feature_dim() == 24);
  // Hand count at width 0.25: channels stem 8, enc 8/16/32/64, dec 64/32/24/24.
  auto conv = [](int64_t k3, int64_t i, int64_t o) { return k3 * i * o + 2 * o; };  // + BN
  auto block = [&](int64_t i, int64_t o) {
    return conv(27, i, o) + conv(27, o, o) + (i != o ? conv(1, i, o) : 0);
  };
  int64_t expect = conv(27, 4, 8) + conv(27, 8, 8);
  const int64_t enc[] = {8, 16, 32, 64}, dec[] = {64, 32, 24, 24}, skip[] = {32, 16, 8, 8};
  int64_t ch = 8;
  for (int l = 0; l < 4; ++l) {
    expect += conv(8, ch, ch) + block(ch, enc[l]);
    ch = enc[l];
  }
  for (int l = 0; l < 4; ++l) {
    expect += conv(8, ch, dec[l]) + block(dec[l] + skip[l], dec[l]);
    ch = dec[l];
  }
  CHECK(bb::count_parameters(*net) == expect);

  auto tiny = limoe::config::load_config(
      limoe::test::source_path("configs/_base_/models/minkunet34-tiny.json").string());
  CHECK(bb::count_parameters(*bb::build_backbone(tiny)) == expect);
  for (const char* f : {"spvcnn34-tiny.json", "frnet-tiny.json"}) {
    auto cfg = limoe::config::load_config(
        limoe::test::source_path(std::string("configs/_base_/models/") + f).string());
    auto n = bb::build_backbone(cfg);
    CHECK(bb::count_parameters(*n) < 1000000);
  }
}

TEST_CASE("registry lists every net and its base config builds it", "[backbones][registry]") {
  auto names = bb::registered_backbones();
  REQUIRE(names == std::vector<std::string>{"minkunet34", "spvcnn34", "frnet"});
  for (const auto& n : names) {
    auto cfg = limoe::config::load_config(limoe::test::source_path(bb::base_config_file(n)).string());
    CHECK(bb::build_backbone(cfg)->type_name() == n);
  }
}

TEST_CASE("backbone configs are strict and errors name the JSON path", "[backbones][config]") {
  auto j = limoe::test::base_backbone_config("minkunet34.json");
  j["widht"] = 0.5;
  std::string e = error_of([&] { bb::build_backbone(j); });
  CHECK_THAT(e, Catch::Contains("model.backbone.widht: unknown key"));

  auto v = limoe::test::base_backbone_config("spvcnn34.json");
  v["voxel"]["szie"] = {1, 1, 1};
  CHECK_THAT(error_of([&] { bb::build_backbone(v); }), Catch::Contains("model.backbone.voxel.szie: unknown key"));
  v = limoe::test::base_backbone_config("spvcnn34.json");
  v["voxel"]["type"] = "spherical";
  CHECK_THAT(error_of([&] { bb::build_backbone(v); }), Catch::Contains("model.backbone.voxel.type"));

  auto f = limoe::test::base_backbone_config("frnet.json");
  f["range"]["hieght"] = 64;
  CHECK_THAT(error_of([&] { bb::build_backbone(f); }), Catch::Contains("model.backbone.range.hieght: unknown key"));
  f = limoe::test::base_backbone_config("frnet.json");
  f["stage_blocks"] = {3, 4};
  CHECK_THAT(error_of([&] { bb::build_backbone(f); }), Catch::Contains("stage_blocks"));
  f = limoe::test::base_backbone_config("frnet.json");
  f["width"] = "wide";
  CHECK_THAT(error_of([&] { bb::build_backbone(f); }), Catch::Contains("model.backbone.width"));
  // Range-image sizes: 0, negative and a 1e6-wide image are refused naming the key and the bounds.
  for (const auto& [key, value, expected] :
       std::vector<std::tuple<std::string, int64_t, std::string>>{{"width", 0, "expected 1 to 16384 columns, got 0"},
                                                                   {"width", -5, "got -5"},
                                                                   {"width", 1000000, "got 1000000"},
                                                                   {"height", 5000, "expected 1 to 1024 rows"}}) {
    f = limoe::test::base_backbone_config("frnet.json");
    f["range"][key] = value;
    CHECK_THAT(error_of([&] { bb::build_backbone(f); }),
               Catch::Contains("model.backbone.range." + key) && Catch::Contains(expected));
  }

  nlohmann::json unknown = {{"type", "pointnet"}};
  CHECK_THAT(error_of([&] { bb::build_backbone(unknown); }),
             Catch::Contains("unknown backbone \"pointnet\"") && Catch::Contains("minkunet34"));
  CHECK_THAT(error_of([&] { bb::build_backbone(nlohmann::json::object()); }), Catch::Contains("model.backbone.type"));
}

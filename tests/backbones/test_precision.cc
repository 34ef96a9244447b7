// backbones/precision.h: BatchNorm folding against the unfolded fp32 forward, bf16 against fp32 on
// the real fixture scans (argmax agreement), bf16 determinism over thread counts, and the refusal
// when the bf16 kernels cannot run (forced tile ISA).
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "backbones/precision.h"
#include "backbones/registry.h"
#include "backbones/single_scan.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/nuscenes_reader.h"
#include "ops/cpu/tile_gemm.h"
#include "tests/backbones/test_scene.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;

namespace {

const std::vector<std::string> kPrecisionNets{"minkunet34", "spvcnn34", "frnet"};

// Gives every BatchNorm statistics of real activations: one train-mode pass without grad over
// `in` with momentum 1, so running mean / var are the batch's (fresh BNs are identities, and a
// fold of an identity would prove nothing). Affine parameters get random values too.
void calibrate_batch_norms(bb::Backbone& net, const bb::BackboneInput& in) {
  torch::NoGradGuard ng;
  for (const auto& m : net.modules()) {
    if (auto* b1 = m->as<torch::nn::BatchNorm1d>()) {
      b1->options.momentum(1.0);
      b1->weight.uniform_(0.5, 1.5);
      b1->bias.normal_(0, 0.3);
    } else if (auto* b2 = m->as<torch::nn::BatchNorm2d>()) {
      b2->options.momentum(1.0);
      b2->weight.uniform_(0.5, 1.5);
      b2->bias.normal_(0, 0.3);
    }
  }
  net.train();
  net.forward(in);
  net.eval();
}

std::shared_ptr<bb::Backbone> calibrated_net(const nlohmann::json& cfg, const bb::BackboneInput& in) {
  torch::manual_seed(11);
  auto net = bb::build_backbone(cfg);
  calibrate_batch_norms(*net, in);
  return net;
}

at::Tensor eval_logits(bb::Backbone& net, const bb::BackboneInput& in) {
  torch::NoGradGuard ng;
  bb::BackboneOutput o = net.forward(in);
  REQUIRE(o.logits.defined());
  REQUIRE(o.logits.scalar_type() == at::kFloat);  // the output contract, whatever ran inside
  REQUIRE(o.point_feats.scalar_type() == at::kFloat);
  return o.logits;
}

// The paper net (all blocks, the paper's voxels / range image) at a quarter of its width, with
// a classifier; `range` picks FRNet's image of that dataset.
nlohmann::json reduced_paper_config(const std::string& net, bool kitti) {
  nlohmann::json j = limoe::test::base_backbone_config(
      net == "frnet" ? (kitti ? "frnet_semantickitti.json" : "frnet.json") : net + ".json");
  j["width"] = 0.25;
  j["num_classes"] = kitti ? 20 : 17;
  return j;
}

bool bf16_possible() { return bb::bf16_unavailable_reason().empty(); }

}  // namespace

TEST_CASE("precision: folded BatchNorm gives the unfolded fp32 forward", "[backbones][precision]") {
  for (const auto& name : kPrecisionNets) {
    DYNAMIC_SECTION(name) {
      const bb::BackboneInput in = limoe::test::make_input(
          {limoe::test::make_scan(limoe::test::kBeams, 120, limoe::test::kUp, limoe::test::kDown, 5)});
      auto net = calibrated_net(limoe::test::tiny_backbone_config(name), in);
      const at::Tensor ref = eval_logits(*net, in);
      const int64_t folded = bb::fold_batch_norms(*net);
      CHECK(folded > 10);
      // Every folded BatchNorm is now a bias add: scale 1/sqrt(var + eps) * gamma exactly 1.
      int64_t unit = 0;
      for (const auto& m : net->modules())
        if (auto* b = m->as<torch::nn::BatchNorm1d>(); b && b->running_mean.abs().max().item<float>() == 0.0f)
          unit += (b->running_var + b->options.eps()).rsqrt().mul(b->weight).eq(1.0f).all().item<bool>();
      CHECK(unit > 0);
      const at::Tensor got = eval_logits(*net, in);
      const double scale = ref.abs().max().item<double>();
      INFO("max |folded - unfolded| = " << (got - ref).abs().max().item<double>() << " of max |logit| " << scale);
      CHECK((got - ref).abs().max().item<double>() <= 1e-5 * (1.0 + scale));
      // Training mode is refused: folding would corrupt the statistics it learns.
      net->train();
      CHECK_THROWS_WITH(bb::fold_batch_norms(*net), Catch::Contains("training mode"));
    }
  }
}

TEST_CASE("precision: bf16 argmax agrees with fp32 on the real fixture scans", "[backbones][precision][fixtures]") {
  if (!bf16_possible()) {
    WARN("skipped: " << bb::bf16_unavailable_reason());
    return;
  }
  const at::Tensor kitti =
      limoe::data::read_kitti_scan(
          limoe::test::fixture("squeezesegv3/sample_data/sequences/00/velodyne/000000.bin").string())
          .points;
  const at::Tensor nusc =
      limoe::data::read_nuscenes_pcd_bin(
          limoe::test::fixture("mmdet3d/demo/data/nuscenes/"
                               "n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin")
              .string())
          .points;
  for (const auto& name : kPrecisionNets) {
    for (const bool is_kitti : {true, false}) {
      DYNAMIC_SECTION(name << (is_kitti ? " SemanticKITTI 00/000000" : " nuScenes LIDAR_TOP")) {
        const bb::BackboneInput in = bb::single_scan_input(is_kitti ? kitti : nusc);
        auto net = calibrated_net(reduced_paper_config(name, is_kitti), in);
        const at::Tensor ref = eval_logits(*net, in);
        bb::apply_precision(*net, bb::Precision::kBFloat16, "test");
        const at::Tensor got = eval_logits(*net, in);
        const double agree = got.argmax(1).eq(ref.argmax(1)).to(at::kDouble).mean().item<double>();
        INFO(ref.size(0) << " points, argmax agreement " << 100.0 * agree << " %, max |logit diff| "
                         << (got - ref).abs().max().item<double>() << " of " << ref.abs().max().item<double>());
        // Floors as measured on 2026-12-17 minus a margin (minkunet34 98.85 / 99.38 %, spvcnn34
        // 98.90 / 99.28 %, frnet 98.00 / 95.57 % on KITTI / nuScenes since its point layers
        // after the encoder run bf16 too; 98.14 / 95.91 % before). These are random-init nets
        // at a quarter of paper width, whose logits are often near-tied; issue 14's 99.5 % target
        // for trained nets is not shown by this test, and FRNet's bf16 2D path is the weak one
        // (docs/benchmarks.md, BF16).
        CHECK(agree >= (name == std::string("frnet") ? 0.95 : 0.985));
        CHECK(!at::equal(got, ref));  // bf16 really ran
      }
    }
  }
}

TEST_CASE("precision: bf16 forward is the same for 1 and 2 threads", "[backbones][precision]") {
  if (!bf16_possible()) {
    WARN("skipped: " << bb::bf16_unavailable_reason());
    return;
  }
  const int before = at::get_num_threads();
  for (const auto& name : kPrecisionNets) {
    DYNAMIC_SECTION(name) {
      const bb::BackboneInput in = limoe::test::make_input(
          {limoe::test::make_scan(limoe::test::kBeams, 120, limoe::test::kUp, limoe::test::kDown, 7)});
      auto net = calibrated_net(limoe::test::tiny_backbone_config(name), in);
      bb::apply_precision(*net, bb::Precision::kBFloat16, "test");
      at::set_num_threads(1);
      const at::Tensor one = eval_logits(*net, in);
      at::set_num_threads(2);
      const at::Tensor two = eval_logits(*net, in);
      const at::Tensor again = eval_logits(*net, in);
      at::set_num_threads(before);
      CHECK(at::equal(one, two));
      CHECK(at::equal(two, again));
    }
  }
}

TEST_CASE("precision: bf16 is refused with one clear message when its kernels cannot run",
          "[backbones][precision]") {
  CHECK(bb::parse_precision("fp32", "--precision") == bb::Precision::kFloat32);
  CHECK(bb::parse_precision("bf16", "--precision") == bb::Precision::kBFloat16);
  CHECK_THROWS_WITH(bb::parse_precision("fp16", "--precision"),
                    Catch::Contains("--precision") && Catch::Contains("fp16") && Catch::Contains("fp32, bf16"));
  const auto isas = limoe::ops::cpu::available_tile_isas();
  for (const auto& isa : isas) {
    if (isa == "avx512") continue;
    DYNAMIC_SECTION("tile ISA forced to " << isa) {
      const std::string previous = limoe::ops::cpu::set_tile_isa(isa);
      const std::string why = bb::bf16_unavailable_reason();
      std::string thrown;
      auto net = bb::build_backbone(limoe::test::tiny_backbone_config("minkunet34"));
      try {
        bb::apply_precision(*net, bb::Precision::kBFloat16, "eval --precision bf16");
      } catch (const std::runtime_error& e) {
        thrown = e.what();
      }
      limoe::ops::cpu::set_tile_isa(previous);
      CHECK(!why.empty());
      CHECK(thrown.rfind("eval --precision bf16: ", 0) == 0);
      CHECK(thrown.find(limoe::ops::cpu::cpu_has_bf16() ? isa : "AVX512_BF16") != std::string::npos);
      CHECK(thrown.find("--precision fp32") != std::string::npos);
      CHECK(thrown.find('\n') == std::string::npos);  // one paragraph
      // Nothing was converted: the refusal comes before any weight changes.
      for (const auto& p : net->parameters()) CHECK(p.scalar_type() == at::kFloat);
    }
  }
  // fp32 never needs the bf16 kernels.
  auto net = bb::build_backbone(limoe::test::tiny_backbone_config("frnet"));
  CHECK_NOTHROW(bb::apply_precision(*net, bb::Precision::kFloat32, "eval"));
}

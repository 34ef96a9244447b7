// A tiny-width net of each kind overfits one synthetic-world scan (mIoU >= 0.9 within a fixed
// step budget), evaluated in eval mode. LIMOE_TEST_VERBOSE=1 prints mIoU every 20 steps.
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <cstdio>
#include <cstdlib>

#include "backbones/registry.h"
#include "limoe/data/synthetic/world.h"
#include "tests/backbones/test_scene.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;
using limoe::test::TestScan;

namespace {

// One scan of the synthetic world (nuScenes-like sensor, 90 azimuth steps, no cameras).
struct WorldScan {
  TestScan scan;
  int64_t num_classes = 0;
};
const WorldScan& world_scan() {
  static WorldScan w = [] {
    auto o = limoe::data::SyntheticOptions::from_preset("nuscenes-like");
    o.azimuth_steps = 90;
    o.num_cameras = 0;
    o.max_range = 40;
    o.seed = 11;
    limoe::data::SyntheticWorld world(o);
    limoe::data::Scan s = world.generate(0);
    WorldScan r;
    r.scan.points = s.points;
    r.scan.labels = s.labels;
    r.num_classes = world.label_map().num_classes();
    return r;
  }();
  return w;
}

double overfit(const std::string& net_name, int64_t steps) {
  torch::manual_seed(4);
  const WorldScan& w = world_scan();
  auto cfg = limoe::test::tiny_backbone_config(net_name);
  cfg["num_classes"] = w.num_classes;
  cfg["bn_momentum"] = 0.5;  // running statistics follow the one scan quickly
  if (net_name == "frnet") cfg["range"]["width"] = 90;  // one column per azimuth step
  auto net = bb::build_backbone(cfg);
  const TestScan& s = w.scan;
  bb::BackboneInput in = limoe::test::make_input({s});
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(0.02));
  net->train();
  auto ce = torch::nn::functional::CrossEntropyFuncOptions().ignore_index(w.num_classes);
  for (int64_t step = 0; step < steps; ++step) {
    opt.zero_grad();
    at::Tensor loss = torch::nn::functional::cross_entropy(net->forward(in).logits, s.labels, ce);
    loss.backward();
    opt.step();
    if (std::getenv("LIMOE_TEST_VERBOSE") && (step + 1) % 20 == 0) {
      net->eval();
      torch::NoGradGuard ng;
      at::Tensor p = net->forward(in).logits.argmax(1);
      at::Tensor k = s.labels != w.num_classes;
      std::fprintf(stderr, "%s step %lld mIoU %.3f\n", net_name.c_str(), static_cast<long long>(step + 1),
                   limoe::test::mean_iou(p.index({k}), s.labels.index({k}), w.num_classes));
      net->train();
    }
  }
  net->eval();
  torch::NoGradGuard ng;
  at::Tensor pred = net->forward(in).logits.argmax(1);
  at::Tensor keep = s.labels != w.num_classes;
  const double miou = limoe::test::mean_iou(pred.index({keep}), s.labels.index({keep}), w.num_classes);
  UNSCOPED_INFO(net_name << ": " << s.points.size(0) << " points, " << w.num_classes
                         << " classes, mIoU after " << steps << " steps = " << miou);
  return miou;
}

}  // namespace

TEST_CASE("MinkUNet: a tiny net overfits one scan", "[backbones][minkunet][overfit]") { CHECK(overfit("minkunet34", 100) >= 0.9); }
TEST_CASE("SPVCNN: a tiny net overfits one scan", "[backbones][spvcnn][overfit]") { CHECK(overfit("spvcnn34", 100) >= 0.9); }
TEST_CASE("FRNet: a tiny net overfits one scan", "[backbones][frnet][overfit]") { CHECK(overfit("frnet", 100) >= 0.9); }

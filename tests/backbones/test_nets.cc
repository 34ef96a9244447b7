// The three nets at tiny width on small ray-cast scans: output contract, views, gradients,
// save/load, point-order equivariance, batch independence, and overfitting one scan.
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <cmath>

#include "backbones/frnet.h"
#include "backbones/registry.h"
#include "tests/backbones/test_scene.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;
using limoe::test::kSceneClasses;
using limoe::test::TestScan;

namespace {

using limoe::test::kBeams;
using limoe::test::kDown;
using limoe::test::kUp;

TestScan scan(uint64_t seed, int64_t azimuths = 120) {
  return limoe::test::make_scan(kBeams, azimuths, kUp, kDown, seed);
}

// Every defined output as a list (for gradients and equality checks).
std::vector<at::Tensor> all_outputs(const bb::BackboneOutput& o) {
  std::vector<at::Tensor> v;
  for (const auto& t : {o.point_feats, o.logits, o.voxel_feats, o.voxel_logits})
    if (t.defined()) v.push_back(t);
  for (const auto& t : o.range_feats) v.push_back(t);
  for (const auto& t : o.range_logits) v.push_back(t);
  return v;
}

void check_contract(const std::string& net_name) {
  torch::manual_seed(0);
  auto net = bb::build_backbone(limoe::test::tiny_backbone_config(net_name));
  REQUIRE(net->type_name() == net_name);
  std::vector<TestScan> scans{scan(1), scan(2)};
  bb::BackboneInput in = limoe::test::make_input(scans);
  const int64_t n = in.points.size(0);
  bb::ForwardStats stats;
  in.stats = &stats;
  net->eval();
  bb::BackboneOutput out;
  {
    torch::NoGradGuard ng;
    out = net->forward(in);
  }
  const int64_t d = net->feature_dim();
  REQUIRE(out.point_feats.sizes() == torch::IntArrayRef({n, d}));
  REQUIRE(out.logits.sizes() == torch::IntArrayRef({n, kSceneClasses}));
  CHECK(torch::isfinite(out.point_feats).all().item<bool>());
  CHECK(torch::isfinite(out.logits).all().item<bool>());
  CHECK(stats.multiply_adds > 0);

  if (net_name == "frnet") {
    auto* f = dynamic_cast<bb::FRNetImpl*>(net.get());
    const int64_t h = f->options.range().height, w = f->options.range().width;
    REQUIRE(out.range_feats.size() == 5);
    for (const auto& m : out.range_feats) CHECK(m.sizes() == torch::IntArrayRef({2, 32, h, w}));
    REQUIRE(out.range_logits.size() == 4);
    for (const auto& m : out.range_logits) CHECK(m.sizes() == torch::IntArrayRef({2, kSceneClasses, h, w}));
    // The range view of eq. 1: the ray caster knows each point's beam and azimuth step.
    at::Tensor rows = torch::cat({scans[0].rows, scans[1].rows}), cols = torch::cat({scans[0].cols, scans[1].cols});
    CHECK(torch::equal(out.range_rows, rows));
    CHECK(torch::equal(out.range_cols, cols));
    CHECK(!out.voxel_feats.defined());
  } else {
    const int64_t m = out.voxel_feats.size(0);
    REQUIRE(out.voxel_feats.sizes() == torch::IntArrayRef({m, d}));
    REQUIRE(out.voxel_coords.sizes() == torch::IntArrayRef({m, 4}));
    REQUIRE(out.voxel_coords.scalar_type() == torch::kInt);
    REQUIRE(out.voxel_logits.sizes() == torch::IntArrayRef({m, kSceneClasses}));
    REQUIRE(out.point_to_voxel.sizes() == torch::IntArrayRef({n}));
    CHECK(out.point_to_voxel.min().item<int64_t>() >= 0);
    CHECK(out.point_to_voxel.max().item<int64_t>() == m - 1);
    // Voxel2Point is a gather through the inverse map.
    CHECK(torch::equal(out.point_feats, out.voxel_feats.index_select(0, out.point_to_voxel)));
    CHECK(torch::equal(out.logits, out.voxel_logits.index_select(0, out.point_to_voxel)));
    // Coordinates: floor(p / 0.25) minus each scan's minimum, computed here in double.
    at::Tensor c = torch::floor(in.points.slice(1, 0, 3).to(torch::kDouble) / 0.25).to(torch::kLong);
    for (int64_t b = 0; b < 2; ++b) {
      at::Tensor mask = in.batch_index == b;
      at::Tensor cb = c.index({mask});
      cb = cb - std::get<0>(cb.min(0));
      at::Tensor got = out.voxel_coords.index_select(0, out.point_to_voxel.index({mask})).to(torch::kLong);
      CHECK(torch::equal(got.select(1, 0), torch::full({cb.size(0)}, b, torch::kLong)));
      CHECK(torch::equal(got.slice(1, 1, 4), cb));
    }
    // Sorted unique voxels.
    at::Tensor keys = out.voxel_coords.to(torch::kLong);
    at::Tensor lin = ((keys.select(1, 0) * 4096 + keys.select(1, 1)) * 4096 + keys.select(1, 2)) * 4096 + keys.select(1, 3);
    CHECK(torch::equal(std::get<0>(lin.sort()), lin));
    CHECK(std::get<0>(at::_unique2(lin)).size(0) == m);
  }

  // Batch independence in eval mode: scan 1 alone gives the rows of scan 1 in the batch.
  bb::BackboneInput single = limoe::test::make_input({scans[1]});
  at::Tensor alone;
  {
    torch::NoGradGuard ng;
    alone = net->forward(single).point_feats;
  }
  const int64_t n0 = scans[0].points.size(0);
  CHECK(torch::allclose(alone, out.point_feats.slice(0, n0, n), 1e-4, 1e-4));
}

void check_gradients(const std::string& net_name) {
  torch::manual_seed(1);
  auto net = bb::build_backbone(limoe::test::tiny_backbone_config(net_name));
  net->train();
  bb::BackboneOutput out = net->forward(limoe::test::make_input({scan(3), scan(4)}));
  at::Tensor loss = torch::zeros({});
  for (const auto& t : all_outputs(out)) loss = loss + (t * torch::randn_like(t)).sum();
  loss.backward();
  int64_t checked = 0;
  for (const auto& p : net->named_parameters()) {
    INFO("parameter " << p.key());
    REQUIRE(p.value().grad().defined());
    CHECK(torch::isfinite(p.value().grad()).all().item<bool>());
    CHECK(p.value().grad().abs().sum().item<double>() > 0);
    ++checked;
  }
  CHECK(checked == static_cast<int64_t>(net->parameters().size()));
}

void check_save_load(const std::string& net_name) {
  torch::manual_seed(2);
  auto cfg = limoe::test::tiny_backbone_config(net_name);
  auto net = bb::build_backbone(cfg);
  bb::BackboneInput in = limoe::test::make_input({scan(5)});
  net->train();
  net->forward(in);  // moves the BN running statistics away from their initial values
  net->eval();
  torch::NoGradGuard ng;
  std::vector<at::Tensor> ref = all_outputs(net->forward(in));
  auto path = limoe::test::scratch_dir("backbone_save") / (net_name + ".pt");
  torch::save(std::static_pointer_cast<torch::nn::Module>(net), path.string());

  auto other = bb::build_backbone(cfg);
  other->eval();
  CHECK(!torch::allclose(all_outputs(other->forward(in))[0], ref[0]));  // a fresh net differs
  auto as_module = std::static_pointer_cast<torch::nn::Module>(other);
  torch::load(as_module, path.string());
  std::vector<at::Tensor> got = all_outputs(other->forward(in));
  REQUIRE(got.size() == ref.size());
  for (size_t i = 0; i < got.size(); ++i) CHECK(torch::equal(got[i], ref[i]));
}

void check_shuffle(const std::string& net_name) {
  torch::manual_seed(3);
  auto net = bb::build_backbone(limoe::test::tiny_backbone_config(net_name));
  net->eval();
  TestScan s = scan(6);
  at::Tensor perm = torch::randperm(s.points.size(0));
  TestScan shuffled = s;
  shuffled.points = s.points.index_select(0, perm);
  torch::NoGradGuard ng;
  bb::BackboneOutput a = net->forward(limoe::test::make_input({s}));
  bb::BackboneOutput b = net->forward(limoe::test::make_input({shuffled}));
  CHECK(torch::allclose(b.point_feats, a.point_feats.index_select(0, perm), 1e-4, 1e-5));
  CHECK(torch::allclose(b.logits, a.logits.index_select(0, perm), 1e-4, 1e-5));
  CHECK(!torch::allclose(b.point_feats, a.point_feats, 1e-4, 1e-5));  // the test can fail
}

}  // namespace

TEST_CASE("MinkUNet: output contract, voxel view and batch independence", "[backbones][minkunet]") { check_contract("minkunet34"); }
TEST_CASE("SPVCNN: output contract, voxel view and batch independence", "[backbones][spvcnn]") { check_contract("spvcnn34"); }
TEST_CASE("FRNet: output contract, range view and batch independence", "[backbones][frnet]") { check_contract("frnet"); }

TEST_CASE("MinkUNet: every parameter gets a finite gradient", "[backbones][minkunet]") { check_gradients("minkunet34"); }
TEST_CASE("SPVCNN: every parameter gets a finite gradient", "[backbones][spvcnn]") { check_gradients("spvcnn34"); }
TEST_CASE("FRNet: every parameter gets a finite gradient", "[backbones][frnet]") { check_gradients("frnet"); }

TEST_CASE("MinkUNet: save then load gives identical outputs", "[backbones][minkunet]") { check_save_load("minkunet34"); }
TEST_CASE("SPVCNN: save then load gives identical outputs", "[backbones][spvcnn]") { check_save_load("spvcnn34"); }
TEST_CASE("FRNet: save then load gives identical outputs", "[backbones][frnet]") { check_save_load("frnet"); }

TEST_CASE("MinkUNet: shuffling the points shuffles the per-point output", "[backbones][minkunet]") { check_shuffle("minkunet34"); }
TEST_CASE("SPVCNN: shuffling the points shuffles the per-point output", "[backbones][spvcnn]") { check_shuffle("spvcnn34"); }
TEST_CASE("FRNet: shuffling the points shuffles the per-point output", "[backbones][frnet]") { check_shuffle("frnet"); }


TEST_CASE("backbone input errors name the field", "[backbones][errors]") {
  auto net = bb::build_backbone(limoe::test::tiny_backbone_config("minkunet34"));
  bb::BackboneInput in = limoe::test::make_input({scan(8)});
  bb::BackboneInput bad = in;
  bad.points = in.points.to(torch::kDouble);
  CHECK_THROWS_WITH(net->forward(bad), Catch::Contains("BackboneInput.points"));
  bad = in;
  bad.batch_index = in.batch_index.slice(0, 1);
  CHECK_THROWS_WITH(net->forward(bad), Catch::Contains("BackboneInput.batch_index"));
  bad = in;
  bad.batch_size = 1;
  bad.batch_index = in.batch_index + 1;
  CHECK_THROWS_WITH(net->forward(bad), Catch::Contains("BackboneInput.batch_index"));
  bad = in;
  bad.points = in.points.clone();
  bad.points[0][0] = NAN;
  CHECK_THROWS_WITH(net->forward(bad), Catch::Contains("NaN"));
}

TEST_CASE("SPVCNN point branch: BatchNorm1d momentum 0.1 / eps 1e-5 (PyTorch defaults, as upstream)",
          "[backbones][spvcnn]") {
  torch::manual_seed(0);
  nlohmann::json cfg = limoe::test::tiny_backbone_config("spvcnn34");
  cfg["bn_momentum"] = 0.02;  // the UNet's sparse BNs keep the config's momentum
  auto net = bb::build_backbone(cfg);
  int point_bns = 0;
  for (const auto& item : net->named_modules()) {
    auto* bn = item.value()->as<torch::nn::BatchNorm1d>();
    if (!bn) continue;
    INFO(item.key());
    const bool point = item.key().rfind("point_transforms.", 0) == 0;
    CHECK(bn->options.momentum().value() == Approx(point ? 0.1 : 0.02));
    CHECK(bn->options.eps() == Approx(1e-5));
    if (!point) continue;
    ++point_bns;
    // PyTorch's running-statistics update with momentum 0.1, computed here by hand from a batch:
    // mean <- 0.9 * 0 + 0.1 * batch mean, var <- 0.9 * 1 + 0.1 * unbiased batch variance.
    bn->reset_running_stats();
    bn->train();
    const int64_t c = bn->options.num_features();
    const at::Tensor x = torch::arange(4 * c, torch::kFloat).reshape({4, c}).pow(1.5);
    bn->forward(x);
    CHECK(torch::allclose(bn->running_mean, 0.1 * x.mean(0), 1e-5, 1e-6));
    const at::Tensor unbiased_var = (x - x.mean(0)).pow(2).sum(0) / static_cast<double>(x.size(0) - 1);
    CHECK(torch::allclose(bn->running_var, 0.9 + 0.1 * unbiased_var, 1e-5, 1e-5));
  }
  CHECK(point_bns == 3);  // one per point MLP (stem -> bottleneck, -> decoder level 2, -> output)
  nlohmann::json bad = cfg;
  bad["point_bn_momentum"] = 1.5;
  CHECK_THROWS_WITH(bb::build_backbone(bad), Catch::Contains("point_bn_momentum"));
}

TEST_CASE("SPVCNN point_branch points: per-point output only, fused after the last point MLP",
          "[backbones][spvcnn]") {
  torch::manual_seed(0);
  nlohmann::json cfg = limoe::test::tiny_backbone_config("spvcnn34");
  cfg["point_branch"] = "points";
  auto net = bb::build_backbone(cfg);
  net->eval();
  bb::BackboneInput in = limoe::test::make_input({scan(1)});
  torch::NoGradGuard ng;
  const bb::BackboneOutput out = net->forward(in);
  // No per-voxel features (they would be the decoder's, before the last fusion), so consumers use
  // point_feats; the voxel map is still given.
  CHECK(!out.voxel_feats.defined());
  CHECK(!out.voxel_logits.defined());
  REQUIRE(out.point_to_voxel.defined());
  REQUIRE(out.point_feats.size(0) == in.points.size(0));
  // Two points of one voxel at different positions get different features (trilinear devoxelize
  // of the raw positions), which a per-voxel output could not give.
  const at::Tensor v = out.point_to_voxel;
  const at::Tensor order = std::get<1>(v.sort());
  const at::Tensor sv = v.index_select(0, order);
  const at::Tensor same = (sv.slice(0, 1) == sv.slice(0, 0, -1)).nonzero();
  REQUIRE(same.size(0) > 0);
  const int64_t k = same[0][0].item<int64_t>();
  const int64_t a = order[k].item<int64_t>(), b = order[k + 1].item<int64_t>();
  CHECK((out.point_feats[a] - out.point_feats[b]).abs().max().item<double>() > 1e-6);
}

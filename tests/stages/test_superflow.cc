// SuperFlow stage 1: each loss term against hand values or a plain-loop InfoNCE, the
// view-consistent superpixels (one class pooled across cameras), the config keys, and a batch of
// the synthetic world's sequences (neighbours, sweeps) through the forward and backward.
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

#include "stages/common/superpixel_pooling.h"
#include "stages/pretrain/view_consistent_superpixels.h"
#include "stages/losses/superflow_loss.h"
#include "stages/pretrain/superflow_batch.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/support/fixtures.h"
#include "tests/support/small_world.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
namespace losses = limoe::stages::losses;
using losses::Superpoints;

at::Tensor longs(std::vector<int64_t> v) { return at::tensor(v, at::kLong); }

// InfoNCE in plain loops (double): mean_i -log(exp(a_i.b_i/t) / sum_j exp(a_i.b_j/t)).
double infonce_loops(const at::Tensor& a, const at::Tensor& b, double t) {
  const auto A = a.to(at::kDouble).contiguous();
  const auto B = b.to(at::kDouble).contiguous();
  const auto x = A.accessor<double, 2>();
  const auto y = B.accessor<double, 2>();
  const int64_t n = A.size(0), d = A.size(1);
  if (n == 0) return 0;
  double total = 0;
  for (int64_t i = 0; i < n; ++i) {
    double denom = 0, pos = 0;
    for (int64_t j = 0; j < n; ++j) {
      double s = 0;
      for (int64_t c = 0; c < d; ++c) s += x[i][c] * y[j][c];
      denom += std::exp(s / t);
      if (j == i) pos = s / t;
    }
    total += std::log(denom) - pos;
  }
  return total / static_cast<double>(n);
}

// A nuScenes-layout synthetic sequence: 3 key frames of one scene, 2 sweeps before each later
// one, one camera with class masks; generated once per process.
fs::path synthetic_sequence() {
  static const fs::path dir = [] {
    return limoe::test::SmallWorld("nuscenes-like", 12)
        .azimuth_steps(360)
        .cameras(1, 224, 112)
        .scans_per_scene(3)
        .sweeps(2)
        .write_nuscenes(limoe::test::scratch_dir("superflow_sequence"), 3);
  }();
  return dir;
}

limoe::stages::PretrainConfig superflow_config(const fs::path& data, const std::string& net,
                                               const nlohmann::json& superflow = nlohmann::json::object()) {
  nlohmann::json backbone = limoe::test::tiny_backbone(net + "-tiny");
  if (net == "frnet") backbone["num_classes"] = 0;
  nlohmann::json j = {
      {"model", {{"backbone", backbone}, {"image_encoder", limoe::test::tiny_image_encoder()}}},
      {"data", {{"train", {{"root", data.string()}, {"label_map", "synthetic"}, {"cameras", {"CAM_FRONT"}}}}}},
      {"pretrain", {{"paradigm", "superflow"}, {"superflow", superflow}, {"image", {{"height", 64}, {"width", 128}}}}}};
  limoe::config::ConfigObject root(j, "", "test");
  limoe::stages::PretrainConfig c = limoe::stages::PretrainConfig::read(root);
  root.finish();
  return c;
}

}  // namespace

TEST_CASE("superflow losses: matched rows and the D2S term by hand", "[stages][superflow]") {
  const at::Tensor ka = at::arange(6, at::kFloat).view({3, 2});
  const at::Tensor kb = at::arange(8, at::kFloat).view({4, 2}) * 10;
  const auto [ra, rb] = losses::matched_rows({ka, longs({1, 3, 5})}, {kb, longs({0, 3, 5, 7})});
  CHECK(at::equal(ra, ka.index_select(0, longs({1, 2}))));
  CHECK(at::equal(rb, kb.index_select(0, longs({1, 2}))));
  const auto [ea, eb] = losses::matched_rows({ka, longs({1, 3, 5})}, {kb.narrow(0, 0, 0), longs({})});
  CHECK(ea.size(0) == 0);
  CHECK(eb.size(0) == 0);
  CHECK_THROWS_WITH(losses::matched_rows({ka, longs({3, 1, 5})}, {kb, longs({0, 3, 5, 7})}),
                    Catch::Contains("strictly ascending"));
  CHECK_THROWS_WITH(losses::matched_rows({ka, longs({1, 3})}, {kb, longs({0, 3, 5, 7})}), Catch::Contains("a.ids"));

  // Sparse superpoints of ids 0 and 2, dense ones of 0, 1, 2: id 1 (seen by the sweeps only) has
  // no partner and is left out. Unit rows e1, e2: logits = I / t, each row's loss
  // log(1 + exp(-1/t)): t = 1 -> 0.3132617, t = 0.5 -> 0.1269280.
  const at::Tensor e = at::eye(2, at::kFloat);
  const Superpoints sparse{e, longs({0, 2})};
  const Superpoints dense{at::stack({e[0], at::full({2}, 7.f), e[1]}), longs({0, 1, 2})};
  CHECK(losses::d2s_consistency_loss(sparse, dense, 1.0).item<double>() == Approx(0.3132617).epsilon(1e-6));
  CHECK(losses::d2s_consistency_loss(sparse, dense, 0.5).item<double>() == Approx(0.1269280).epsilon(1e-6));
  // Swapped partners: the positive is the off-diagonal 0: log(1 + exp(1)) = 1.3132617.
  const Superpoints crossed{at::stack({e[1], e[0]}), longs({0, 2})};
  CHECK(losses::d2s_consistency_loss(sparse, crossed, 1.0).item<double>() == Approx(1.3132617).epsilon(1e-6));
}

TEST_CASE("superflow losses: the temporal term equals a plain-loop InfoNCE over shared ids", "[stages][superflow]") {
  at::manual_seed(4);
  const at::Tensor k = at::randn({5, 3}, at::kDouble), p = at::randn({3, 3}, at::kDouble), n = at::randn({4, 3}, at::kDouble);
  const Superpoints key{k, longs({2, 4, 6, 8, 10})};
  const Superpoints prev{p, longs({4, 5, 10})};       // shares 4, 10
  const Superpoints next{n, longs({0, 2, 8, 10})};    // shares 2, 8, 10
  const double want = 0.5 * (infonce_loops(k.index_select(0, longs({1, 4})), p.index_select(0, longs({0, 2})), 0.07) +
                             infonce_loops(k.index_select(0, longs({0, 3, 4})), n.index_select(0, longs({1, 2, 3})), 0.07));
  CHECK(losses::temporal_contrastive_loss(key, {prev, next}, 0.07).item<double>() == Approx(want).epsilon(1e-10));
  // One neighbour: its term alone; none: 0, still part of the graph.
  CHECK(losses::temporal_contrastive_loss(key, {prev}, 0.07).item<double>() ==
        Approx(infonce_loops(k.index_select(0, longs({1, 4})), p.index_select(0, longs({0, 2})), 0.07)).epsilon(1e-10));
  const at::Tensor kg = k.clone().set_requires_grad(true);
  const at::Tensor none = losses::temporal_contrastive_loss({kg, key.ids}, {}, 0.07);
  CHECK(none.item<double>() == 0.0);
  none.backward();
  CHECK(kg.grad().defined());
}

TEST_CASE("superflow_total: weighted sum with the spatial terms averaged, bad weights refused", "[stages][superflow]") {
  const auto l = losses::superflow_total({at::scalar_tensor(1.0), at::scalar_tensor(2.0), at::scalar_tensor(6.0)},
                                         at::scalar_tensor(0.5), at::scalar_tensor(0.25), {2.0, 3.0, 4.0});
  CHECK(l.spatial.item<double>() == Approx(3.0));
  CHECK(l.total.item<double>() == Approx(2.0 * 3.0 + 3.0 * 0.5 + 4.0 * 0.25));
  CHECK_THROWS_WITH(losses::superflow_total({}, at::scalar_tensor(0.0), at::scalar_tensor(0.0), {}),
                    Catch::Contains("no spatial term"));
  CHECK_THROWS_WITH(losses::superflow_total({at::scalar_tensor(1.0)}, at::scalar_tensor(0.0), at::scalar_tensor(0.0),
                                            {1.0, -1.0, 1.0}),
                    Catch::Contains("weights"));
}

TEST_CASE("view-consistent superpixels: one class is one superpixel across cameras (hand values)", "[stages][superflow]") {
  // One scan, two cameras 1 x 3 pixels; classes 0..2, ignore = 3 (4 ids a scan). Camera 0 shows
  // classes [1, 1, 2], camera 1 [1, 3, 0]. Pairs: point 0 -> cam 0 px 0 (class 1), point 1 ->
  // cam 0 px 2 (class 2), point 2 -> cam 1 px 0 (class 1).
  const at::Tensor m0 = longs({1, 1, 2}).view({1, 3}), m1 = longs({1, 3, 0}).view({1, 3});
  const at::Tensor s0 = limoe::stages::class_superpixels(m0, 3, "cam0"), s1 = limoe::stages::class_superpixels(m1, 3, "cam1");
  const auto offsets = limoe::stages::view_consistent_offsets({2}, 4);
  CHECK(offsets == std::vector<int64_t>{0, 0});
  CHECK(limoe::stages::view_consistent_offsets({2, 1}, 4) == std::vector<int64_t>{0, 0, 4});
  const at::Tensor pixel_ids = at::stack({s0 + offsets[0], s1 + offsets[1]});
  const at::Tensor feats3d = at::tensor({1.f, 0.f, 0.f, 1.f, 0.f, 1.f}).view({3, 2});
  // 2D features [V, D, h, w]: camera 0 pixels (1,0) (3,0) (0,2); camera 1 pixels (5,5) (9,9) (0,4).
  const at::Tensor feats2d = at::tensor({1.f, 3.f, 0.f, 0.f, 0.f, 2.f, 5.f, 9.f, 0.f, 5.f, 9.f, 4.f}).view({2, 2, 1, 3});
  const auto pooled = limoe::stages::pool_superpixels(feats3d, longs({0, 1, 2}), longs({1, 2, 1}), feats2d, pixel_ids, 4);
  CHECK(at::equal(pooled.kept, longs({1, 2})));
  // Class 1: k = mean(point 0, point 2) from both cameras = (0.5, 0.5); q = mean of its three
  // pixels (1,0), (3,0), (5,5) = (3, 5/3). Class 2: k = (0, 1), q = (0, 2).
  const at::Tensor want_k = at::tensor({0.5f, 0.5f, 0.f, 1.f}).view({2, 2});
  const at::Tensor want_q = at::tensor({3.f, 5.f / 3.f, 0.f, 2.f}).view({2, 2});
  CHECK(at::allclose(pooled.k, want_k, 1e-6, 1e-6));
  CHECK(at::allclose(pooled.q, want_q, 1e-6, 1e-6));
  CHECK(at::equal(pooled.counts, longs({2, 1})));
  CHECK_THROWS_WITH(limoe::stages::class_superpixels(at::Tensor(), 3, "scan.bin camera CAM_FRONT"),
                    Catch::Contains("scan.bin camera CAM_FRONT") && Catch::Contains("mask.png"));
  CHECK_THROWS_WITH(limoe::stages::class_superpixels(longs({0, 4}).view({1, 2}), 3, "m.png"), Catch::Contains("[0, 3]"));
}

TEST_CASE("superflow config: defaults, strict keys, the slic + temporal conflict", "[stages][superflow][config]") {
  nlohmann::json j = {{"model", {{"backbone", {{"type", "minkunet34"}}}, {"image_encoder", limoe::test::tiny_image_encoder()}}},
                      {"data", {{"train", {{"root", "/nonexistent"}}}}},
                      {"pretrain", {{"paradigm", "superflow"}}}};
  {
    limoe::config::ConfigObject root(j, "", "cfg.json");
    const auto c = limoe::stages::PretrainConfig::read(root);
    CHECK(c.paradigm == limoe::stages::Paradigm::kSuperflow);
    CHECK(c.superflow.sweeps == 2);
    CHECK(c.superflow.superpixels == limoe::stages::SuperpixelSource::kClassMask);
    CHECK(c.superflow.uses_neighbours());
  }
  auto fails = [&](const nlohmann::json& pre, const std::string& text) {
    j["pretrain"] = pre;
    limoe::config::ConfigObject root(j, "", "cfg.json");
    CHECK_THROWS_WITH(limoe::stages::PretrainConfig::read(root), Catch::Contains(text));
  };
  fails({{"paradigm", "superflw"}}, "pretrain.paradigm");
  fails({{"superflow", {{"sweeps", 2}}}}, "pretrain.superflow: only read with");
  fails({{"paradigm", "superflow"}, {"superflow", {{"sweep", 2}}}}, "pretrain.superflow.sweep: unknown key");
  fails({{"paradigm", "superflow"}, {"superflow", {{"sweeps", -1}}}}, "pretrain.superflow.sweeps");
  fails({{"paradigm", "superflow"}, {"superflow", {{"weights", {{"d2s", -2}}}}}}, "pretrain.superflow.weights.d2s");
  fails({{"paradigm", "superflow"}, {"superflow", {{"superpixels", "slic"}}}}, "weights.temporal to 0");
  j["pretrain"] = {{"paradigm", "superflow"}, {"superflow", {{"superpixels", "slic"}, {"weights", {{"temporal", 0}}}}}};
  limoe::config::ConfigObject root(j, "", "cfg.json");
  CHECK_FALSE(limoe::stages::PretrainConfig::read(root).superflow.uses_neighbours());
}

// The trainable parts get gradients from the three terms; the teacher none.
static void check_superflow_gradients(limoe::stages::PretrainModelImpl& model,
                                      const limoe::stages::SuperflowForward& f) {
  for (const auto* term : {&f.losses.spatial, &f.losses.d2s, &f.losses.temporal}) {
    REQUIRE(std::isfinite(term->item<double>()));
    CHECK(term->item<double>() > 0);
  }
  CHECK(f.losses.total.item<double>() ==
        Approx(f.losses.spatial.item<double>() + f.losses.d2s.item<double>() + f.losses.temporal.item<double>()));
  f.losses.total.backward();
  double g = 0;
  for (const auto& p : model.backbone->parameters())
    if (p.grad().defined()) g += p.grad().abs().sum().item<double>();
  CHECK(g > 0);
  for (const auto& p : model.head_2d->parameters()) CHECK(p.grad().abs().sum().item<double>() > 0);
  for (const auto& p : model.image_encoder->parameters()) CHECK_FALSE(p.grad().defined());
}

TEST_CASE("stage 1 superflow on a synthetic sequence: batch layout, three finite terms, gradients", "[stages][superflow]") {
  const fs::path data = synthetic_sequence();
  limoe::stages::PretrainTask task(superflow_config(data, "minkunet34"));
  auto model = std::dynamic_pointer_cast<limoe::stages::PretrainModelImpl>(task.build_model());
  task.set_train_mode(*model);
  limoe::stages::BatchPlan plan;
  plan.items = {{0, 1}, {2, 2}};  // a scene's first and last key frame: one neighbour each stands in
  const auto batch = task.make_batch(plan);
  const auto& t = batch.tensors;
  // Scans: 2 key | 2 previous | 2 next | 2 dense clouds.
  REQUIRE(batch.scans.size() == 8);
  CHECK(t.at("neighbours_found").item<int64_t>() == 2);
  // Scan 0 starts the scene (no sweeps), scan 2 has 2 sweeps of its own.
  CHECK(t.at("sweeps_used").item<int64_t>() == 2);
  const auto& off = batch.scans.offsets;
  CHECK(off[7] - off[6] == batch.scans.scans[0].num_points());  // dense of scan 0 = its key sweep alone
  CHECK(off[8] - off[7] > 2 * (off[2] - off[1]));               // scan 2 + two sweeps
  // Class superpixels: synthetic has 15 classes + ignore = 16 ids per scan, shared by the frames.
  CHECK(t.at("num_superpixels").item<int64_t>() == 32);
  CHECK(t.at("prev.num_superpixels").item<int64_t>() == 32);
  // The dense cloud holds the key sweep, so it has at least the key frame's pairs.
  CHECK(t.at("dense.pair_points").size(0) >= t.at("pair_points").size(0));
  CHECK(t.at("dense.pair_ids").max().item<int64_t>() < 32);
  const auto f = limoe::stages::superflow_forward(*model, batch, task.config());
  CHECK(f.kept > 4);
  check_superflow_gradients(*model, f);
  // The same item twice from the same seed is the same batch (all draws from the item's seed).
  plan.items = {{1, 9}};
  const auto a = task.make_batch(plan), b = task.make_batch(plan);
  CHECK(at::equal(a.scans.points, b.scans.points));
  CHECK(at::equal(a.tensors.at("dense.pair_ids"), b.tensors.at("dense.pair_ids")));
  CHECK(a.tensors.at("neighbours_found").item<int64_t>() == 2);
}

TEST_CASE("stage 1 superflow with FRNet (per-point embeddings): finite terms and gradients", "[stages][superflow]") {
  limoe::stages::PretrainTask task(superflow_config(synthetic_sequence(), "frnet"));
  auto model = std::dynamic_pointer_cast<limoe::stages::PretrainModelImpl>(task.build_model());
  task.set_train_mode(*model);
  limoe::stages::BatchPlan plan;
  plan.items = {{1, 3}};
  const auto batch = task.make_batch(plan);
  REQUIRE(batch.scans.size() == 4);
  check_superflow_gradients(*model, limoe::stages::superflow_forward(*model, batch, task.config()));
}

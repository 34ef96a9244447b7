// SMS (stage 3): projected labels against slow loops, the total loss against its parts computed
// separately, a few training steps (loss falling, parameter groups, evaluation and class loadings),
// eval-mode rules (no noise, prediction = fused argmax), subsets, voxel + point mode, strategies.
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "limoe/config/config.h"
#include "stages/analysis/analyze.h"
#include "stages/losses/boundary_loss.h"
#include "stages/losses/cross_entropy.h"
#include "stages/losses/lovasz_softmax.h"
#include "stages/sms/projected_labels.h"
#include "stages/sms/sms_task.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::SmsConfig;
using limoe::stages::SmsModelImpl;
using limoe::stages::SmsTask;

using limoe::test::engine_of;

SmsConfig read_sms(const nlohmann::json& j) { return limoe::test::read_stage_config<SmsConfig>(j); }

limoe::stages::BatchPlan sms_plan(std::vector<int64_t> indices) { return limoe::test::plan_of(indices, 7); }

// Slow majority vote: per group, count non-ignored labels, most votes then lowest id; none -> C.
std::vector<int64_t> slow_majority(const at::Tensor& labels, const at::Tensor& groups, int64_t G, int64_t C) {
  std::vector<std::vector<int64_t>> votes(static_cast<size_t>(G), std::vector<int64_t>(static_cast<size_t>(C), 0));
  const at::Tensor lc = labels.contiguous(), gc = groups.contiguous();
  const int64_t* l = lc.data_ptr<int64_t>();
  const int64_t* g = gc.data_ptr<int64_t>();
  for (int64_t i = 0; i < labels.size(0); ++i)
    if (l[i] < C) ++votes[static_cast<size_t>(g[i])][static_cast<size_t>(l[i])];
  std::vector<int64_t> out(static_cast<size_t>(G), C);
  for (size_t k = 0; k < out.size(); ++k) {
    int64_t n = 0;
    for (int64_t c = 0; c < C; ++c)
      if (votes[k][static_cast<size_t>(c)] > n) n = votes[k][static_cast<size_t>(c)], out[k] = c;
  }
  return out;
}

// Slow first-point label: per group, the label of its lowest-index point (ignore included); none -> C.
std::vector<int64_t> slow_first_point(const at::Tensor& labels, const at::Tensor& groups, int64_t G, int64_t C) {
  std::vector<int64_t> out(static_cast<size_t>(G), C);
  std::vector<bool> seen(static_cast<size_t>(G), false);
  for (int64_t i = 0; i < labels.size(0); ++i) {
    const auto k = static_cast<size_t>(groups[i].item<int64_t>());
    if (!seen[k]) seen[k] = true, out[k] = labels[i].item<int64_t>();
  }
  return out;
}

// `fast` (a group-label function of limoe::stages) against its slow loop `slow` on random labels in
// 0..5 over 40 groups with C = 5 (so label 5 is out of range like an ignore id), for N = 0, 1, 7, 500.
template <typename Fast, typename Slow>
void check_group_labels_against_loop(uint64_t seed, Fast fast, Slow slow) {
  torch::manual_seed(seed);
  for (int64_t n : {0, 1, 7, 500}) {
    const at::Tensor l = at::randint(0, 6, {n}, at::kLong), g = at::randint(0, 40, {n}, at::kLong);
    const at::Tensor got = fast(l, g, 40, 5);
    const std::vector<int64_t> want = slow(l, g, 40, 5);
    for (int64_t i = 0; i < 40; ++i) CHECK(got[i].item<int64_t>() == want[static_cast<size_t>(i)]);
  }
}

}  // namespace

TEST_CASE("first_point_labels: hand example and slow loop", "[stages][sms]") {
  // Group 0: points 0, 1, 2 with labels {2, 2, 1} -> 2 (point 0); group 1: {3 (point 3), 1} -> 3 even
  // though a vote would tie to 1; group 2: first point unlabelled -> C; group 3: empty -> C;
  // group 4: points 6, 7, 8 = {ignore, 0, 0} -> C although a vote says 0 (upstream indexes the labels).
  const int64_t C = 4;
  const at::Tensor labels = at::tensor({2, 2, 1, 3, 1, 4, 4, 0, 0}, at::kLong);
  const at::Tensor groups = at::tensor({0, 0, 0, 1, 1, 2, 4, 4, 4}, at::kLong);
  CHECK(at::equal(limoe::stages::first_point_labels(labels, groups, 5, C), at::tensor({2, 3, 4, 4, 4}, at::kLong)));
  // Out of order: the lowest index wins, not the lowest group position.
  CHECK(at::equal(limoe::stages::first_point_labels(at::tensor({1, 0, 2}, at::kLong), at::tensor({1, 0, 1}, at::kLong), 2, 3),
                  at::tensor({0, 1}, at::kLong)));
  check_group_labels_against_loop(5, limoe::stages::first_point_labels, slow_first_point);
  CHECK_THROWS_WITH(limoe::stages::first_point_labels(labels, groups, 3, C), Catch::Contains("groups outside"));
}

TEST_CASE("majority_labels and range_image_labels: hand example and slow loop", "[stages][sms]") {
  // Group 0: {2, 2, 1} -> 2; group 1: {1, 3} tie -> 1; group 2: only ignore -> C; group 3: empty -> C;
  // group 4: {0, ignore, ignore} -> 0 (the ignore label does not vote).
  const int64_t C = 4;
  const at::Tensor labels = at::tensor({2, 2, 1, 3, 1, 4, 0, 4, 4}, at::kLong);
  const at::Tensor groups = at::tensor({0, 0, 0, 1, 1, 2, 4, 4, 4}, at::kLong);
  CHECK(at::equal(limoe::stages::majority_labels(labels, groups, 5, C), at::tensor({2, 1, 4, 4, 0}, at::kLong)));
  // Random sweep against the loop.
  check_group_labels_against_loop(3, limoe::stages::majority_labels, slow_majority);
  // Range image: two scans, 2x3 pixels.
  const at::Tensor rl = limoe::stages::range_image_labels(at::tensor({1, 1, 0, 2}, at::kLong), at::tensor({0, 0, 0, 1}, at::kLong),
                                                          at::tensor({0, 0, 1, 1}, at::kLong), at::tensor({2, 2, 0, 1}, at::kLong),
                                                          2, 2, 3, 3);
  CHECK(at::equal(rl, at::tensor({3, 3, 1, 0, 3, 3, 3, 3, 3, 3, 2, 3}, at::kLong).view({2, 2, 3})));
  CHECK_THROWS_WITH(limoe::stages::majority_labels(labels, groups, 3, C), Catch::Contains("groups outside"));
}

TEST_CASE("SMS: the total loss equals the sum of its parts computed separately", "[stages][sms]") {
  nlohmann::json j = limoe::test::tiny_sms_config({"range", "voxel", "point"});
  j["sms"]["loss"]["voxel"]["lovasz"] = 3.0;  // a non-default weight must be honoured too
  torch::manual_seed(4);
  SmsTask task(read_sms(j));
  auto model = std::dynamic_pointer_cast<SmsModelImpl>(task.build_model());
  model->train();
  const auto batch = task.make_batch(sms_plan({0, 1}));
  const auto f = task.forward(*model, batch.scans);
  const auto d = task.losses(f, batch.scans);
  const int64_t C = task.num_classes();
  REQUIRE(C == 15);
  const at::Tensor& y = batch.scans.labels;
  namespace L = limoe::stages::losses;

  // Fused CE: the mixture's per-point logits.
  const double fused = L::cross_entropy(f.mix.fused, y, C).item<double>();
  // Range: labels per pixel by a slow vote; per frustum head CE (over all pixels, FRNet's mmdet
  // default), Lovasz and Boundary (unlabelled pixels as a class), SUMMED over the 4 heads as FRNet
  // sums its auxiliary heads' loss terms; + CE on FRNet's per-point logits. The present forms'
  // alternatives ("mean" / "labelled" / "masked") give the second set.
  const auto& r = f.outputs[0];
  REQUIRE(r.range_logits.size() == 4);
  const int64_t B = r.range_logits[0].size(0), H = r.range_logits[0].size(2), W = r.range_logits[0].size(3);
  const at::Tensor pixel = (batch.scans.batch_index * H + r.range_rows) * W + r.range_cols;
  const auto pv = slow_majority(y, pixel, B * H * W, C);
  const at::Tensor pix = at::tensor(pv, at::kLong).view({B, H, W});
  REQUIRE((pix == C).any().item<bool>());  // empty pixels exist, so the forms differ
  double rce = 0, rlov = 0, rbnd = 0, rce_old = 0, rbnd_old = 0;
  for (const auto& h : r.range_logits) {
    rce += L::cross_entropy_over_all(h, pix, C).item<double>();
    rlov += L::lovasz_softmax(h, pix, C).item<double>();
    rbnd += L::boundary_loss_unlabelled_as_class(h, pix, C).item<double>();
    rce_old += L::cross_entropy(h, pix, C).item<double>() / 4;
    rbnd_old += L::boundary_loss(h, pix, C).item<double>() / 4;
  }
  const double rpce = L::cross_entropy(f.point_logits[0], y, C).item<double>();
  // Voxel: the first point's label per voxel (slow loop), CE + 3 Lovasz (the weight set above).
  const auto& v = f.outputs[1];
  const int64_t nv = v.voxel_logits.size(0);
  const at::Tensor vl = at::tensor(slow_first_point(y, v.point_to_voxel, nv, C), at::kLong);
  const at::Tensor vl_vote = at::tensor(slow_majority(y, v.point_to_voxel, nv, C), at::kLong);
  const double vce = L::cross_entropy(v.voxel_logits, vl, C).item<double>();
  const double vlov = L::lovasz_softmax(v.voxel_logits, vl, C).item<double>();
  // Point: CE on SPVCNN's per-point logits.
  const double pce = L::cross_entropy(f.point_logits[2], y, C).item<double>();

  CHECK(d.at("fused.ce").item<double>() == Approx(fused).epsilon(1e-6));
  CHECK(d.at("range.ce").item<double>() == Approx(rce).epsilon(1e-5));
  CHECK(d.at("range.lovasz").item<double>() == Approx(rlov).epsilon(1e-5));
  CHECK(d.at("range.boundary").item<double>() == Approx(rbnd).epsilon(1e-5));
  CHECK(d.at("range.point_ce").item<double>() == Approx(rpce).epsilon(1e-6));
  CHECK(d.at("voxel.ce").item<double>() == Approx(vce).epsilon(1e-6));
  CHECK(d.at("voxel.lovasz").item<double>() == Approx(vlov).epsilon(1e-6));
  CHECK(d.at("point.ce").item<double>() == Approx(pce).epsilon(1e-6));
  const double total = fused + (rce + 2 * rlov + rbnd + rpce) + (vce + 3 * vlov) + pce;
  CHECK(d.at("loss").item<double>() == Approx(total).epsilon(1e-5));
  CHECK(d.at("range").item<double>() == Approx(rce + 2 * rlov + rbnd + rpce).epsilon(1e-5));

  // The earlier forms stay available as config values.
  {
    nlohmann::json o = j;
    o["sms"]["loss"]["range"]["heads"] = "mean";
    o["sms"]["loss"]["range"]["ce_average"] = "labelled";
    o["sms"]["loss"]["range"]["boundary_unlabelled"] = "masked";
    o["sms"]["loss"]["voxel"]["labels"] = "vote";
    SmsTask old(read_sms(o));
    const auto od = old.losses(f, batch.scans);
    CHECK(od.at("range.ce").item<double>() == Approx(rce_old).epsilon(1e-5));
    CHECK(od.at("range.lovasz").item<double>() == Approx(rlov / 4).epsilon(1e-5));
    CHECK(od.at("range.boundary").item<double>() == Approx(rbnd_old).epsilon(1e-5));
    CHECK(od.at("voxel.ce").item<double>() == Approx(L::cross_entropy(v.voxel_logits, vl_vote, C).item<double>()).epsilon(1e-6));
    CHECK(std::abs(od.at("range.boundary").item<double>() - rbnd) > 1e-4);
    o["sms"]["loss"]["range"]["heads"] = "average";
    CHECK_THROWS_WITH(read_sms(o), Catch::Contains("heads") && Catch::Contains("\"sum\" or \"mean\""));
  }

  // The literal formula (no FRHead CE): the total drops by exactly that part.
  j["sms"]["loss"]["range"]["point_ce"] = 0.0;
  SmsTask literal(read_sms(j));
  CHECK(literal.losses(f, batch.scans).at("loss").item<double>() == Approx(total - rpce).epsilon(1e-5));

  // Gradient reaches every net and the gate.
  d.at("loss").backward();
  for (size_t i = 0; i < model->nets.size(); ++i) {
    double g = 0;
    for (const auto& p : model->nets[i]->parameters())
      if (p.grad().defined()) g += p.grad().abs().sum().item<double>();
    CHECK(g > 0);
  }
  CHECK(model->moe->w_gate.grad().abs().sum().item<double>() > 0);
}

TEST_CASE("SMS training: loss falls, parameter groups, eval from the fused logits, class loadings", "[stages][sms]") {
  const fs::path dir = limoe::test::scratch_dir("sms_train");
  nlohmann::json j = limoe::test::tiny_sms_config({"range", "voxel", "point"});
  j["augment"] = limoe::test::no_augment();
  j = limoe::test::with_engine(j, 5, 0.01);
  SmsTask task(read_sms(j));
  limoe::stages::Trainer trainer(task, engine_of(j), limoe::test::quiet_run(dir, j));
  auto rec = std::make_shared<limoe::test::LossRecorder>();
  trainer.add_hook(rec);
  auto eval = std::make_shared<limoe::stages::SmsEvalHook>(task);
  trainer.add_hook(eval);
  trainer.train();
  REQUIRE(rec->loss.size() == 5);
  for (const auto& [s, l] : rec->loss) CHECK(std::isfinite(l));
  CHECK(rec->loss.at(5) < rec->loss.at(1));

  // Trunks at sms.backbone_lr (0.001), heads and the MoE at optimizer.lr (0.01).
  std::map<std::string, double> lr;
  for (const auto& g : trainer.param_groups()) lr[g.name] = g.max_lr;
  CHECK(lr.at("range.backbone.") == Approx(0.001));
  CHECK(lr.at("voxel.backbone.") == Approx(0.001));
  CHECK(lr.at("point.backbone.") == Approx(0.001));
  CHECK(lr.at("range.backbone.decode_head.") == Approx(0.01));
  CHECK(lr.at("range.backbone.frustum_heads.") == Approx(0.01));
  CHECK(lr.at("voxel.backbone.head.") == Approx(0.01));
  CHECK(lr.at("point.backbone.head.") == Approx(0.01));
  CHECK(lr.at("default") == Approx(0.01));
  for (const auto& g : trainer.param_groups())
    if (g.name == "default")
      for (const auto& p : g.parameters) CHECK(p.rfind("moe.", 0) == 0);

  // Evaluation: written at the end, per-net mIoU beside the fused one.
  REQUIRE(!eval->last().is_null());
  CHECK(eval->last()["nets"].size() == 3);
  CHECK(eval->last()["scans"] == 2);
  CHECK(fs::exists(dir / "eval.json"));
  std::ifstream csv(dir / "loadings" / "sms_class.csv");
  REQUIRE(csv.good());
  std::string header;
  std::getline(csv, header);
  CHECK(header == "class,label,points,share_range,share_voxel,share_point,load_range,load_voxel,load_point");
  std::vector<std::string> rows;
  for (std::string line; std::getline(csv, line);) rows.push_back(line);
  REQUIRE(rows.size() == 15);
  CHECK(rows[0].rfind("0,road,", 0) == 0);

  // Eval mode: no noise (two runs agree) and the prediction is the fused argmax.
  auto& m = dynamic_cast<SmsModelImpl&>(trainer.model());
  const auto e1 = task.evaluate(m, *task.val_data());
  const auto e2 = task.evaluate(m, *task.val_data());
  CHECK(e1.fused.counts() == e2.fused.counts());
  m.eval();
  torch::NoGradGuard ng;
  auto scan = task.val_data()->get(0);
  scan.cameras.clear();
  const auto one = limoe::data::collate({scan});
  const auto f = task.forward(m, one);
  limoe::metrics::ConfusionMatrix cm(task.num_classes());
  cm.update(f.mix.fused.argmax(1), one.labels);
  const auto e0 = task.evaluate(m, *task.val_data(), nullptr, 1);
  CHECK(e0.fused.counts() == cm.counts());

  // analyze on the SMS run.
  limoe::stages::analysis::AnalyzeOptions o;
  o.config = j;
  o.source = "test";
  o.checkpoint = (dir / "checkpoints" / "last.ckpt").string();
  o.out_dir = (dir / "analysis").string();
  const auto r = limoe::stages::analysis::analyze_run(o);
  CHECK(r.stage == "sms");
  CHECK(r.summary["miou"].get<double>() == Approx(eval->last()["miou"].get<double>()));
  CHECK(fs::exists(dir / "analysis" / "sms_class_eval.png"));
}

TEST_CASE("SMS: subsets, voxel + point mode, mixing strategies and config errors", "[stages][sms]") {
  struct Case {
    std::vector<std::string> nets;
    std::string strategy;
  };
  const std::vector<Case> cases{{{"voxel", "point"}, "moe"},  {{"range", "voxel"}, "moe"},
                                {{"range", "point"}, "moe"},  {{"range", "voxel", "point"}, "concat"},
                                {{"range", "voxel", "point"}, "add"}, {{"range", "voxel", "point"}, "average"}};
  for (const auto& c : cases) {
    INFO(c.strategy << " " << c.nets[0] << "+" << c.nets[1]);
    torch::manual_seed(6);
    SmsTask task(read_sms(limoe::test::tiny_sms_config(c.nets, c.strategy, 1)));
    auto model = std::dynamic_pointer_cast<SmsModelImpl>(task.build_model());
    model->train();
    const auto batch = task.make_batch(sms_plan({0}));
    const auto d = task.losses(task.forward(*model, batch.scans), batch.scans);
    CHECK(std::isfinite(d.at("loss").item<double>()));
    for (const auto& n : c.nets) CHECK(d.count(n) == 1);
    CHECK(d.count("range") == static_cast<size_t>(std::count(c.nets.begin(), c.nets.end(), "range")));
    d.at("loss").backward();
  }
  nlohmann::json j = limoe::test::tiny_sms_config({"voxel", "point"});
  j["model"]["nets"]["voxel"]["loss"] = "range";
  torch::manual_seed(0);
  SmsTask bad(read_sms(j));
  auto model = std::dynamic_pointer_cast<SmsModelImpl>(bad.build_model());
  const auto batch = bad.make_batch(sms_plan({0}));
  CHECK_THROWS_WITH(bad.losses(bad.forward(*model, batch.scans), batch.scans), Catch::Contains("no range-image logits"));
  j = limoe::test::tiny_sms_config({"voxel", "point"});
  j["model"]["nets"]["point"]["loss"] = "points";
  CHECK_THROWS_WITH(read_sms(j), Catch::Contains("model.nets.point.loss"));
  j = limoe::test::tiny_sms_config({"voxel", "point"});
  j["sms"]["loss"]["voxel"]["lovaz"] = 1.0;
  CHECK_THROWS_WITH(read_sms(j), Catch::Contains("lovaz"));
}

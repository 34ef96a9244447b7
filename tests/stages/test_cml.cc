// CML (stage 2): the superpoint embeddings against a slow reference of the MoE mix and the pooling,
// a few training steps on the synthetic world (loss finite and falling, frozen experts unchanged,
// student and MoE trained, gates recorded per beam and distance), expert subsets and strategies,
// three identical MinkUNet experts, config errors, and `analyze` on the run.
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "limoe/config/config.h"
#include "stages/analysis/analyze.h"
#include "stages/engine/checkpoint.h"
#include "stages/cml/cml_task.h"
#include "stages/losses/contrastive_loss.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::CmlConfig;
using limoe::stages::CmlModelImpl;
using limoe::stages::CmlTask;

using limoe::test::engine_of;

CmlConfig read_cml(const nlohmann::json& j) { return limoe::test::read_stage_config<CmlConfig>(j); }

limoe::stages::BatchPlan cml_plan(std::vector<int64_t> indices) { return limoe::test::plan_of(indices, 100); }

std::map<std::string, torch::Tensor> snapshot(const torch::nn::Module& m) {
  std::map<std::string, torch::Tensor> out;
  for (const auto& p : m.named_parameters(true)) out[p.key()] = p.value().detach().clone();
  for (const auto& b : m.named_buffers(true)) out[b.key()] = b.value().detach().clone();
  return out;
}

}  // namespace

TEST_CASE("CML forward: K^moe and K^l equal a slow reference of the gated mix and superpoint means", "[stages][cml]") {
  torch::manual_seed(1);
  CmlTask task(read_cml(limoe::test::tiny_cml_config({"range", "voxel", "point"})));
  auto model_ptr = std::dynamic_pointer_cast<CmlModelImpl>(task.build_model());
  CmlModelImpl& model = *model_ptr;
  // Non-zero gate weights so the gates are not uniform.
  {
    torch::NoGradGuard g;
    model.moe->w_gate.normal_(0, 1.0);
  }
  task.set_train_mode(model);
  const auto batch = task.make_batch(cml_plan({0, 1}));
  const auto f = task.forward(model, batch);

  const at::Tensor pp = batch.tensors.at("pair_points"), ids = batch.tensors.at("pair_ids");
  const int64_t total = batch.tensors.at("num_superpixels").item<int64_t>();
  REQUIRE(pp.size(0) > 20);
  REQUIRE(f.kept > 4);
  const int64_t D = 16, E = 3;
  const at::Tensor g = f.gates.to(at::kDouble);
  CHECK(g.sum(1).sub(1).abs().max().item<double>() < 1e-5);
  // Reference: loop over pairs, sum the gated experts per superpixel, divide by the count.
  std::vector<std::vector<double>> acc(static_cast<size_t>(total), std::vector<double>(D, 0.0));
  std::vector<int64_t> count(static_cast<size_t>(total), 0);
  std::vector<at::Tensor> ex;
  for (int64_t e = 0; e < E; ++e) ex.push_back(f.expert_feats[static_cast<size_t>(e)].to(at::kDouble).contiguous());
  const auto ga = g.accessor<double, 2>();
  const auto ppa = pp.accessor<int64_t, 1>();
  const auto ida = ids.accessor<int64_t, 1>();
  for (int64_t m = 0; m < pp.size(0); ++m) {
    const int64_t p = ppa[m], s = ida[m];
    ++count[static_cast<size_t>(s)];
    for (int64_t e = 0; e < E; ++e) {
      const auto xa = ex[static_cast<size_t>(e)].accessor<double, 2>();
      for (int64_t d = 0; d < D; ++d) acc[static_cast<size_t>(s)][static_cast<size_t>(d)] += ga[p][e] * xa[p][d];
    }
  }
  const at::Tensor km = f.k_moe.to(at::kDouble).contiguous();
  const auto kma = km.accessor<double, 2>();
  int64_t row = 0;
  double max_err = 0;
  for (int64_t s = 0; s < total; ++s) {
    if (count[static_cast<size_t>(s)] == 0) continue;
    for (int64_t d = 0; d < D; ++d)
      max_err = std::max(max_err, std::abs(acc[static_cast<size_t>(s)][static_cast<size_t>(d)] / count[static_cast<size_t>(s)] -
                                           kma[row][d]));
    ++row;
  }
  CHECK(row == f.kept);
  CHECK(max_err < 1e-5);
  // The loss is the contrastive loss of the pooled student against the pooled mixture.
  CHECK(f.loss.item<double>() ==
        Approx(limoe::stages::losses::contrastive_loss(f.k_student, f.k_moe, 0.07).item<double>()).epsilon(1e-6));
  // The student's pooled rows are unit-vector means (norm <= 1).
  CHECK(f.k_student.norm(2, 1).max().item<double>() <= 1.0 + 1e-5);
  // Every view keeps the point order: all experts see the same number of points as the student.
  const auto inputs = std::any_cast<std::shared_ptr<limoe::stages::CmlInputs>>(batch.extra);
  for (const auto& b : inputs->expert_inputs) CHECK(b.num_points() == batch.scans.num_points());
  // Augmentations differ per net (augment_per_net): the views are not the same points.
  CHECK_FALSE(at::allclose(inputs->expert_inputs[0].points, batch.scans.points));
  CHECK(at::equal(inputs->expert_inputs[0].points.select(1, 3), batch.scans.points.select(1, 3)));
}

TEST_CASE("CML training: loss falls, frozen experts unchanged, student and MoE trained, gates recorded", "[stages][cml]") {
  const fs::path dir = limoe::test::scratch_dir("cml_train");
  // Expert weights come through init_from (a torch archive of an EmbeddingNet), as from stage 1.
  nlohmann::json j = limoe::test::tiny_cml_config({"range", "voxel", "point"});
  std::map<std::string, std::map<std::string, torch::Tensor>> files;
  for (const std::string v : {"range", "voxel", "point"}) {
    torch::manual_seed(40);
    limoe::stages::EmbeddingNet net(j["model"]["experts"][v]["backbone"], 16, "x");
    const std::string path = (dir / (v + ".pt")).string();
    torch::save(net, path);
    files[v] = snapshot(*net);
    j["model"]["experts"][v]["init_from"] = {{"path", path}};
  }
  j["augment"] = limoe::test::no_augment();
  j = limoe::test::with_engine(j, 5, 0.01);
  CmlTask task(read_cml(j));
  limoe::stages::Trainer trainer(task, engine_of(j), limoe::test::quiet_run(dir / "run", j));
  auto rec = std::make_shared<limoe::test::LossRecorder>();
  trainer.add_hook(rec);
  trainer.add_hook(std::make_shared<limoe::stages::CmlLoadingHook>(task));
  torch::manual_seed(5);
  CmlModelImpl fresh(task.config(), false);  // the student's init, for "it moved"
  trainer.train();
  REQUIRE(rec->loss.size() == 5);
  for (const auto& [step, l] : rec->loss) CHECK(std::isfinite(l));
  CHECK(rec->loss.at(5) < rec->loss.at(1));

  auto& m = dynamic_cast<CmlModelImpl&>(trainer.model());
  // Frozen experts: every parameter and buffer (BN statistics) equals the loaded file.
  for (size_t e = 0; e < m.experts.size(); ++e) {
    const auto now = snapshot(*m.experts[e]);
    const auto& want = files[task.config().experts[e].name];
    REQUIRE(now.size() == want.size());
    for (const auto& [k, t] : want) CHECK(at::equal(now.at(k), t));
  }
  for (const auto& p : m.named_parameters(true))
    if (p.key().rfind("experts.", 0) == 0) CHECK_FALSE(p.value().requires_grad());
  // The student and the MoE layer moved.
  const auto s0 = snapshot(*fresh.student), s1 = snapshot(*m.student);
  double moved = 0;
  for (const auto& [k, t] : s0) moved += (s1.at(k) - t).abs().sum().item<double>();
  CHECK(moved > 0);
  CHECK(m.moe->w_gate.abs().sum().item<double>() > 0);  // zero-initialised, trained
  // The optimizer holds no expert parameter.
  for (const auto& g : trainer.param_groups())
    for (const auto& name : g.parameters) CHECK(name.rfind("experts.", 0) != 0);

  // Gates recorded on every training point: 32 beam bins, 6 distance bins, counts add up.
  const auto& beam = task.beam_loading();
  CHECK(beam.num_bins() == 32);
  CHECK(task.distance_loading().num_bins() == 6);
  CHECK(beam.experts() == std::vector<std::string>{"range", "voxel", "point"});
  CHECK(beam.total_points() > 0);
  CHECK(beam.total_points() == Approx(task.distance_loading().total_points()));
  std::ifstream csv(dir / "run" / "loadings" / "cml_beam.csv");
  REQUIRE(csv.good());
  std::string header;
  std::getline(csv, header);
  CHECK(header == "beam,label,points,share_range,share_voxel,share_point,load_range,load_voxel,load_point");
  int rows = 0;
  for (std::string line; std::getline(csv, line);) ++rows;
  CHECK(rows == 32);
  CHECK(fs::exists(dir / "run" / "loadings" / "cml_distance.png"));

  // analyze: eval-mode gates of the finished run, same bins.
  limoe::stages::analysis::AnalyzeOptions o;
  o.config = j;
  o.source = "test";
  o.checkpoint = (dir / "run" / "checkpoints" / "last.ckpt").string();
  o.out_dir = (dir / "analysis").string();
  const auto r = limoe::stages::analysis::analyze_run(o);
  CHECK(r.stage == "cml");
  CHECK(r.files.size() == 4);
  std::ifstream dcsv(dir / "analysis" / "cml_distance_eval.csv");
  std::getline(dcsv, header);
  CHECK(header.rfind("distance,label,points,", 0) == 0);
  std::vector<std::string> labels;
  for (std::string line; std::getline(dcsv, line);) labels.push_back(line.substr(0, line.find(',', line.find(',') + 1)));
  CHECK(labels == std::vector<std::string>{"0,0-10", "1,10-20", "2,20-30", "3,30-40", "4,40-50", "5,50+"});
}

TEST_CASE("CML: expert subsets, mixing strategies and three identical MinkUNet experts build and run", "[stages][cml]") {
  struct Case {
    std::vector<std::string> experts;
    std::string strategy;
  };
  const std::vector<Case> cases{{{"range", "voxel"}, "moe"},    {{"range", "point"}, "moe"}, {{"voxel", "point"}, "moe"},
                                {{"range", "voxel", "point"}, "concat"}, {{"range", "voxel", "point"}, "add"},
                                {{"range", "voxel", "point"}, "average"}};
  for (const auto& c : cases) {
    INFO(c.strategy << " with " << c.experts.size() << " experts, first " << c.experts[0]);
    torch::manual_seed(2);
    CmlTask task(read_cml(limoe::test::tiny_cml_config(c.experts, c.strategy, 1)));
    auto model = std::dynamic_pointer_cast<CmlModelImpl>(task.build_model());
    task.set_train_mode(*model);
    limoe::stages::BatchPlan p = cml_plan({0});
    const auto f = task.forward(*model, task.make_batch(p));
    CHECK(f.gates.size(1) == static_cast<int64_t>(c.experts.size()));
    CHECK(std::isfinite(f.loss.item<double>()));
    f.loss.backward();
    double g = 0;
    for (const auto& q : model->student->parameters())
      if (q.grad().defined()) g += q.grad().abs().sum().item<double>();
    CHECK(g > 0);
    if (c.strategy != "moe") CHECK(f.gates.sub(1.0 / c.experts.size()).abs().max().item<double>() < 1e-6);
  }
  // Three MinkUNets as the experts (representation-diversity ablation).
  nlohmann::json j = limoe::test::tiny_cml_config({"a", "b", "c"});
  j["model"]["experts"] = nlohmann::json::object();
  for (const char* n : {"a", "b", "c"}) j["model"]["experts"][n]["backbone"] = limoe::test::tiny_backbone("minkunet34-tiny");
  torch::manual_seed(3);
  CmlTask task(read_cml(j));
  auto model = std::dynamic_pointer_cast<CmlModelImpl>(task.build_model());
  const auto f = task.forward(*model, task.make_batch(cml_plan({0})));
  CHECK(f.gates.size(1) == 3);
  CHECK(std::isfinite(f.loss.item<double>()));
}

TEST_CASE("CML config errors name the key", "[stages][cml]") {
  nlohmann::json j = limoe::test::tiny_cml_config({"range", "voxel", "point"});
  j["model"]["use_experts"] = {"range", "lidar"};
  CHECK_THROWS_WITH(read_cml(j), Catch::Contains("model.use_experts") && Catch::Contains("lidar"));
  j["model"]["use_experts"] = {"range"};
  CHECK_THROWS_WITH(read_cml(j), Catch::Contains("2 to 3 nets"));
  j = limoe::test::tiny_cml_config({"range", "voxel"});
  j["model"]["moe"]["strategy"] = "max";
  CHECK_THROWS_WITH(read_cml(j), Catch::Contains("model.moe.strategy"));
  j = limoe::test::tiny_cml_config({"range", "voxel"});
  j["cml"]["temprature"] = 0.1;
  CHECK_THROWS_WITH(read_cml(j), Catch::Contains("temprature"));
  j = limoe::test::tiny_cml_config({"range", "voxel"});
  j["model"]["experts"]["range"]["init_from"] = {{"path", "/nonexistent/stage1.ckpt"}};
  torch::manual_seed(0);
  CmlTask task(read_cml(j));
  CHECK_THROWS_WITH(task.build_model(), Catch::Contains("model.experts.range.init_from") &&
                                            Catch::Contains("/nonexistent/stage1.ckpt"));
}

TEST_CASE("CML / stage-1 embeddings of SPVCNN with point_branch points use the fused per-point output",
          "[stages][cml][spvcnn]") {
  // Issue 16 item 5: in "points" mode the per-voxel rows are the decoder's before the last point
  // fusion; the embedding must be head_3d of the final per-point features, one row per point.
  nlohmann::json b = limoe::test::tiny_backbone("spvcnn34-tiny");
  const auto batch = [] {
    CmlTask task(read_cml(limoe::test::tiny_cml_config({"voxel", "point"})));
    return task.make_batch(cml_plan({0})).scans;
  }();
  const auto in = limoe::backbones::BackboneInput::from_batch(batch);
  for (const std::string mode : {"points", "voxels"}) {
    INFO(mode);
    b["point_branch"] = mode;
    torch::manual_seed(3);
    limoe::stages::EmbeddingNet net(b, 16, "x");
    net->eval();
    torch::NoGradGuard ng;
    const auto rows = net->forward(in);
    const auto out = net->backbone->forward(in);
    if (mode == "points") {
      CHECK(!rows.point_rows.defined());
      REQUIRE(rows.feats.size(0) == in.points.size(0));
      CHECK(at::allclose(rows.feats, net->head_3d->forward(out.point_feats), 1e-5, 1e-6));
    } else {
      REQUIRE(rows.point_rows.defined());
      CHECK(at::allclose(rows.to_points(), net->head_3d->forward(out.point_feats), 1e-5, 1e-6));
    }
  }
}

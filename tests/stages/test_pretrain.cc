// Stage 1 (image-to-LiDAR): superpixel pooling against a hand-computed example, the batch's global
// superpixel ids, the superpixel cache, one step on the real nuScenes keyframe (6 cameras), all
// three nets on the synthetic world, falling loss and a bit-identical resume.
#include <ATen/ATen.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"
#include "limoe/data/image_io.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/geometry/image_pairing.h"
#include "stages/engine/checkpoint.h"
#include "stages/pretrain/pretrain_task.h"
#include "stages/common/superpixel_pooling.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::PretrainTask;
using limoe::stages::PretrainConfig;

at::Tensor t2(std::vector<std::vector<double>> rows) {
  at::Tensor t = at::empty({static_cast<int64_t>(rows.size()), static_cast<int64_t>(rows[0].size())}, at::kFloat);
  for (size_t r = 0; r < rows.size(); ++r)
    for (size_t c = 0; c < rows[r].size(); ++c) t[r][c] = rows[r][c];
  return t;
}

// -log softmax_j(k_i . q_j / tau)[i], averaged over i, in double with explicit loops.
double reference_loss(const at::Tensor& k, const at::Tensor& q, double tau) {
  const auto K = k.to(at::kDouble), Q = q.to(at::kDouble);
  const int64_t S = K.size(0), D = K.size(1);
  double total = 0;
  for (int64_t i = 0; i < S; ++i) {
    std::vector<double> s(static_cast<size_t>(S));
    double mx = -1e300;
    for (int64_t j = 0; j < S; ++j) {
      double dot = 0;
      for (int64_t d = 0; d < D; ++d) dot += K[i][d].item<double>() * Q[j][d].item<double>();
      s[static_cast<size_t>(j)] = dot / tau;
      mx = std::max(mx, s[static_cast<size_t>(j)]);
    }
    double z = 0;
    for (double v : s) z += std::exp(v - mx);
    total += -(s[static_cast<size_t>(i)] - mx - std::log(z));
  }
  return total / static_cast<double>(S);
}

limoe::geometry::CameraView hand_view(const at::Tensor& sp, std::vector<int64_t> points, std::vector<int64_t> rows,
                                      std::vector<int64_t> cols) {
  limoe::geometry::CameraView v;
  v.superpixels = sp;
  v.num_superpixels = sp.max().item<int64_t>() + 1;
  v.image = at::zeros({3, sp.size(0), sp.size(1)});
  v.point_index = at::tensor(points, at::kLong);
  v.rows = at::tensor(rows, at::kLong);
  v.cols = at::tensor(cols, at::kLong);
  return v;
}

limoe::data::Scan points_scan(int64_t n, const std::string& id) {
  limoe::data::Scan s;
  s.points = at::rand({n, 4});
  s.id = s.source = id;
  return s;
}

// The example: view 0 (scan A, 3 points) has 2 superpixels, view 1 (scan B, 2 points) has 3.
std::vector<limoe::stages::PretrainItem> hand_items() {
  const at::Tensor sp0 = at::tensor({0, 0, 1, 0, 1, 1}, at::kLong).view({2, 3});
  const at::Tensor sp1 = at::tensor({0, 1, 2, 0, 1, 2}, at::kLong).view({2, 3});
  limoe::stages::PretrainItem a, b;
  a.scan = points_scan(3, "A");
  a.views.push_back(hand_view(sp0, {0, 1, 2}, {0, 1, 0}, {0, 2, 2}));  // superpixels 0, 1, 1
  b.scan = points_scan(2, "B");
  b.views.push_back(hand_view(sp1, {1, 0}, {0, 1}, {2, 2}));  // superpixels 2, 2 of view 1
  return {a, b};
}

// 2D features of the example: channel 0 and channel 1 of each 2x3 view.
at::Tensor hand_feats_2d() {
  at::Tensor f = at::zeros({2, 2, 2, 3});
  f[0][0] = t2({{1, 2, 3}, {4, 5, 6}});
  f[0][1] = t2({{0, 0, 1}, {1, 0, 0}});
  f[1][0] = t2({{1, 1, 1}, {2, 2, 2}});
  f[1][1] = t2({{3, 0, 0}, {1, 0, 0}});
  return f;
}

void check_rows(const at::Tensor& got, std::vector<std::vector<double>> want) {
  REQUIRE(got.size(0) == static_cast<int64_t>(want.size()));
  for (size_t r = 0; r < want.size(); ++r)
    for (size_t c = 0; c < want[r].size(); ++c) CHECK(got[r][c].item<double>() == Approx(want[r][c]).margin(1e-6));
}

PretrainConfig tiny_config(const fs::path& data, const std::string& net) {
  nlohmann::json j = {
      {"model", {{"backbone", limoe::test::tiny_backbone(net + "-tiny")}, {"image_encoder", limoe::test::tiny_image_encoder()}}},
      {"data", {{"train", {{"root", data.string()}, {"label_map", "synthetic"}}}}},
      {"pretrain", {{"superpixels", {{"num_segments", 150}}}}}};
  limoe::config::ConfigObject root(j, "", "test");
  PretrainConfig c = PretrainConfig::read(root);
  root.finish();
  return c;
}

nlohmann::json engine_json(int64_t max_steps, int64_t checkpoint_every) {
  return {{"train",
           {{"max_steps", max_steps}, {"batch_size", 2}, {"num_workers", 1}, {"seed", 3}, {"log_every", 1},
            {"checkpoint", {{"every", checkpoint_every}, {"at_end", true}}}}},
          {"optimizer", {{"lr", 0.01}, {"weight_decay", 0.01}}},
          {"scheduler", {{"type", "constant"}}}};
}

limoe::stages::EngineConfig engine(const nlohmann::json& j) {
  limoe::config::ConfigObject root(j, "", "test");
  auto e = limoe::stages::EngineConfig::read(root);
  root.finish();
  return e;
}

}  // namespace

TEST_CASE("pool_superpixels: hand-computed example (points and voxels), and the loss on it", "[stages][pretrain]") {
  auto batch = limoe::stages::collate_pretrain(hand_items());
  // Global ids: view 0 keeps 0..1, view 1 is shifted by 2 (ids 2..4).
  CHECK(batch.tensors.at("num_superpixels").item<int64_t>() == 5);
  CHECK(at::equal(batch.tensors.at("pair_points"), at::tensor({0, 1, 2, 4, 3}, at::kLong)));
  CHECK(at::equal(batch.tensors.at("pair_ids"), at::tensor({0, 1, 1, 4, 4}, at::kLong)));
  CHECK(at::equal(batch.tensors.at("pixel_ids")[1], at::tensor({2, 3, 4, 2, 3, 4}, at::kLong).view({2, 3})));
  CHECK(batch.scans.num_points() == 5);

  const at::Tensor f3 = t2({{1, 0}, {0, 1}, {1, 1}, {2, 0}, {0, 2}});
  const auto pooled = limoe::stages::pool_superpixels(f3, batch.tensors.at("pair_points"), batch.tensors.at("pair_ids"),
                                                      hand_feats_2d(), batch.tensors.at("pixel_ids"), 5);
  // Superpixels 2 and 3 (view 1) own no pair: dropped.
  CHECK(at::equal(pooled.kept, at::tensor({0, 1, 4}, at::kLong)));
  CHECK(at::equal(pooled.counts, at::tensor({1, 2, 2}, at::kLong)));
  check_rows(pooled.k, {{1, 0}, {0.5, 1}, {1, 1}});
  // q: all pixels of the superpixel, paired or not.
  check_rows(pooled.q, {{7.0 / 3, 1.0 / 3}, {14.0 / 3, 1.0 / 3}, {1.5, 0}});

  // Voxel nets: pairs reach voxels through point_to_voxel; a voxel counts once per pair.
  const at::Tensor p2v = at::tensor({0, 0, 1, 1, 2}, at::kLong);
  const at::Tensor vox = t2({{1, 0}, {0, 1}, {3, 3}});
  const auto pv = limoe::stages::pool_superpixels(vox, p2v.index_select(0, batch.tensors.at("pair_points")),
                                                  batch.tensors.at("pair_ids"), hand_feats_2d(),
                                                  batch.tensors.at("pixel_ids"), 5);
  check_rows(pv.k, {{1, 0}, {0.5, 0.5}, {1.5, 2}});

  const auto loss = limoe::stages::losses::contrastive_loss(pooled.k, pooled.q, 0.07);
  CHECK(loss.item<double>() == Approx(reference_loss(pooled.k, pooled.q, 0.07)).epsilon(1e-5));

  // Gradients flow into both sides.
  at::Tensor a = f3.clone().set_requires_grad(true), b = hand_feats_2d().set_requires_grad(true);
  auto p = limoe::stages::pool_superpixels(a, batch.tensors.at("pair_points"), batch.tensors.at("pair_ids"), b,
                                           batch.tensors.at("pixel_ids"), 5);
  limoe::stages::losses::contrastive_loss(p.k, p.q, 0.07).backward();
  CHECK(a.grad().abs().sum().item<double>() > 0);
  CHECK(b.grad().abs().sum().item<double>() > 0);
  // Superpixel 3 (view 1, middle column) has no pair: its pixels get no gradient.
  CHECK(b.grad()[1].select(2, 1).abs().sum().item<double>() == 0.0);

  CHECK_THROWS_WITH(limoe::stages::pool_superpixels(f3, at::tensor({7}, at::kLong), at::tensor({0}, at::kLong),
                                                    hand_feats_2d(), batch.tensors.at("pixel_ids"), 5),
                    Catch::Contains("pair_rows outside"));
}

TEST_CASE("fused 2D pooling equals Head2d's full-resolution maps + segment mean (values and gradients)",
          "[stages][pretrain]") {
  torch::manual_seed(4);
  for (const auto& size : std::vector<std::array<int64_t, 4>>{{5, 7, 17, 23}, {4, 4, 4, 4}, {1, 3, 6, 9}}) {
    const int64_t h = size[0], w = size[1], H = size[2], W = size[3], V = 3, C = 6, D = 5;
    limoe::stages::Head2d head(C, D);
    const at::Tensor x = at::randn({V, C, h, w});
    // Disjoint ids per view: view v uses [10 v, 10 v + 7); id 10v+6 may stay empty.
    at::Tensor ids = at::randint(0, 6, {V, H, W}, at::kLong) + at::arange(V, at::kLong).view({V, 1, 1}) * 10;
    const int64_t total = 10 * V;
    const at::Tensor ref = limoe::stages::superpixel_means(head->forward(x, H, W), ids, total);
    const at::Tensor fused = head->pool(x, ids, total);
    REQUIRE(fused.sizes() == ref.sizes());
    CHECK((fused - ref).abs().max().item<double>() < 1e-5);
    // Gradients through both paths for the same upstream gradient.
    const at::Tensor g = at::randn({total, D});
    head->zero_grad();
    at::Tensor xa = x.clone().set_requires_grad(true);
    (limoe::stages::superpixel_means(head->forward(xa, H, W), ids, total) * g).sum().backward();
    const at::Tensor gx_ref = xa.grad().clone(), gw_ref = head->proj->weight.grad().clone();
    head->zero_grad();
    at::Tensor xb = x.clone().set_requires_grad(true);
    (head->pool(xb, ids, total) * g).sum().backward();
    CHECK((xb.grad() - gx_ref).abs().max().item<double>() < 1e-4 * (1 + gx_ref.abs().max().item<double>()));
    CHECK((head->proj->weight.grad() - gw_ref).abs().max().item<double>() <
          1e-4 * (1 + gw_ref.abs().max().item<double>()));
    // Overlapping ids across views (run serially) give the same as the reference too.
    at::Tensor shared = at::randint(0, 4, {V, H, W}, at::kLong);
    CHECK((head->pool(x, shared, 4) - limoe::stages::superpixel_means(head->forward(x, H, W), shared, 4))
              .abs().max().item<double>() < 1e-5);
  }
}

TEST_CASE("SuperpixelCache: memory hits, PNG round trip, one SLIC per key", "[stages][pretrain]") {
  const auto dir = limoe::test::scratch_dir("s1_spcache");
  limoe::geometry::SuperpixelOptions o;
  const at::Tensor ids = at::randint(0, 300, {6, 10}, at::kLong);
  int calls = 0;
  auto compute = [&] {
    ++calls;
    return ids;
  };
  {
    limoe::stages::SuperpixelCache c(dir.string(), o, 6, 10);
    CHECK(at::equal(c.get("00/000001", "image_2", compute), ids));
    CHECK(at::equal(c.get("00/000001", "image_2", compute), ids));
    CHECK(calls == 1);
    CHECK(c.hits() == 1);
    CHECK(fs::exists(c.file_for("00/000001", "image_2")));
  }
  limoe::stages::SuperpixelCache again(dir.string(), o, 6, 10);
  CHECK(at::equal(again.get("00/000001", "image_2", compute), ids));
  CHECK(calls == 1);
  CHECK(again.disk_hits() == 1);
  limoe::stages::SuperpixelCache wrong_size(dir.string(), o, 6, 11);
  CHECK_THROWS_WITH(wrong_size.get("x", "y", compute), Catch::Contains("superpixels must be [6, 11]"));
}

TEST_CASE("stage 1: one step on the real nuScenes keyframe (6 cameras, calibration)", "[stages][pretrain][nuscenes]") {
  namespace data = limoe::data;
  const fs::path root = limoe::test::fixture("mmdet3d/demo/data/nuscenes");
  const fs::path calib_path = limoe::test::fixture("mmdet3d/derived/nuscenes_demo_ca9a282c_calib.json");
  std::ifstream in(calib_path);
  const nlohmann::json calib = nlohmann::json::parse(in);
  data::Scan scan = data::read_nuscenes_pcd_bin(
      (root / "n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin").string());
  scan.id = "ca9a282c";
  REQUIRE(scan.num_points() == 34688);
  // docs/fixtures.md: points inside each image (depth > 1 m, 1-px margin).
  const std::map<std::string, int64_t> manifest_pairs{{"CAM_FRONT", 3053}, {"CAM_FRONT_RIGHT", 3076},
                                                      {"CAM_FRONT_LEFT", 3696}, {"CAM_BACK", 4820},
                                                      {"CAM_BACK_LEFT", 4089}, {"CAM_BACK_RIGHT", 3369}};
  for (const auto& [name, _] : manifest_pairs) {
    const auto& c = calib.at("cameras").at(name);
    data::Camera cam;
    cam.name = name;
    cam.image_path = (calib_path.parent_path() / c.at("img_path").get<std::string>()).string();
    cam.image = data::read_image_rgb(cam.image_path);
    cam.height = cam.image.size(0);
    cam.width = cam.image.size(1);
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) cam.intrinsics[r * 3 + k] = c.at("cam2img")[r][k].get<double>();
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 4; ++k) cam.lidar_to_cam[r * 4 + k] = c.at("lidar2cam")[r][k].get<double>();
    scan.cameras.push_back(cam);
  }
  REQUIRE(scan.cameras.size() == 6);
  REQUIRE(scan.cameras[0].width == 1600);

  // The upstream rule (LiMoE / SLidR: depth > 1 m, 0 < u < W - 1, 0 < v < H - 1), counted here
  // from the calibration with plain tensor algebra.
  std::map<std::string, int64_t> upstream_pairs;
  {
    const at::Tensor xyz1 = at::cat({scan.points.slice(1, 0, 3).to(at::kDouble),
                                     at::ones({scan.num_points(), 1}, at::kDouble)}, 1);
    for (const auto& cam : scan.cameras) {
      const at::Tensor l2c = at::tensor(std::vector<double>(cam.lidar_to_cam.begin(), cam.lidar_to_cam.end()),
                                        at::kDouble).view({4, 4});
      const at::Tensor k = at::tensor(std::vector<double>(cam.intrinsics.begin(), cam.intrinsics.end()),
                                      at::kDouble).view({3, 3});
      const at::Tensor pc = xyz1.matmul(l2c.t()).slice(1, 0, 3);
      const at::Tensor uvw = pc.matmul(k.t());
      const at::Tensor z = pc.select(1, 2), u = uvw.select(1, 0) / uvw.select(1, 2), v = uvw.select(1, 1) / uvw.select(1, 2);
      const at::Tensor keep = (z > 1.0) & (u > 0) & (u < cam.width - 1) & (v > 0) & (v < cam.height - 1);
      upstream_pairs[cam.name] = keep.sum().item<int64_t>();
    }
  }
  limoe::geometry::PairingOptions pairing;  // 224 x 448, depth > 1 m, SLIC 150, upstream margins
  limoe::stages::SuperpixelCache cache("", pairing.superpixels, pairing.height, pairing.width);
  {
    // The earlier rule (1-px margin) gives the fixture manifest's counts.
    limoe::geometry::PairingOptions devkit = pairing;
    devkit.upstream_pixels = false;
    devkit.compute_superpixels = false;
    for (const auto& cam : scan.cameras) {
      const auto view = limoe::geometry::make_camera_view(scan, cam, devkit);
      CHECK(view.point_index.size(0) == manifest_pairs.at(cam.name));
    }
  }
  limoe::stages::Rng rng(11);
  auto item = limoe::stages::make_pretrain_item(scan, pairing, 0.5, limoe::stages::AugmentConfig{}, cache, rng);
  REQUIRE(item.views.size() == 6);
  int64_t total_pairs = 0;
  for (size_t v = 0; v < 6; ++v) {
    CHECK(item.views[v].point_index.size(0) == upstream_pairs.at(scan.cameras[v].name));
    CHECK(upstream_pairs.at(scan.cameras[v].name) >= manifest_pairs.at(scan.cameras[v].name));
    CHECK(item.views[v].image.sizes() == at::IntArrayRef({3, 224, 448}));
    CHECK(item.views[v].num_superpixels > 50);
    CHECK(item.views[v].num_superpixels < 400);
    total_pairs += item.views[v].point_index.size(0);
  }
  CHECK(cache.misses() == 6);
  // The augmentation moved the points (rotation, scale), not the pairs.
  CHECK_FALSE(at::equal(item.scan.points, scan.points));
  CHECK(at::equal(item.scan.points.select(1, 3), scan.points.select(1, 3)));

  auto batch = limoe::stages::collate_pretrain({item});
  limoe::stages::PretrainModel model(limoe::test::tiny_backbone("minkunet34-tiny"), limoe::test::tiny_image_encoder(), 64);
  model->train();
  model->image_encoder->eval();
  // The heads' outputs are unit vectors (per voxel / per pixel).
  {
    torch::NoGradGuard ng;
    auto out = model->backbone->forward(limoe::backbones::BackboneInput::from_batch(batch.scans));
    REQUIRE(out.point_to_voxel.defined());
    CHECK(model->head_3d->forward(out.voxel_feats).norm(2, 1).sub(1).abs().max().item<double>() < 1e-5);
    auto q = model->head_2d->forward(model->image_encoder->forward(batch.tensors.at("images")), 224, 448);
    CHECK(q.sizes() == at::IntArrayRef({6, 64, 224, 448}));
    CHECK(q.norm(2, 1).sub(1).abs().max().item<double>() < 1e-5);
  }
  const auto f = limoe::stages::pretrain_forward(*model, batch, 0.07, limoe::stages::losses::ContrastiveForm::kReleased);
  CHECK(f.pairs == total_pairs);
  CHECK(f.kept > 100);
  CHECK(f.kept <= batch.tensors.at("num_superpixels").item<int64_t>());
  CHECK(f.k.sizes() == at::IntArrayRef({f.kept, 64}));
  const auto& loss = f.loss;
  REQUIRE(std::isfinite(loss.item<double>()));
  CHECK(loss.item<double>() > 0);
  loss.backward();
  double backbone_grad = 0;
  int64_t backbone_with_grad = 0, backbone_params = 0;
  for (const auto& p : model->backbone->parameters()) {
    ++backbone_params;
    if (p.grad().defined()) {
      ++backbone_with_grad;
      backbone_grad += p.grad().abs().sum().item<double>();
    }
  }
  CHECK(backbone_with_grad == backbone_params);
  CHECK(backbone_grad > 0);
  for (const auto& p : model->head_2d->parameters()) CHECK(p.grad().abs().sum().item<double>() > 0);
  for (const auto& p : model->head_3d->parameters()) CHECK(p.grad().abs().sum().item<double>() > 0);
  for (const auto& p : model->image_encoder->parameters()) {
    CHECK_FALSE(p.requires_grad());
    CHECK_FALSE(p.grad().defined());
  }
}

TEST_CASE("stage 1 on the synthetic world: FRNet, MinkUNet and SPVCNN forward and backward", "[stages][pretrain]") {
  const fs::path data = limoe::test::synthetic_dataset(4, 5);
  for (const std::string net : {"frnet", "spvcnn34", "minkunet34"}) {
    DYNAMIC_SECTION(net) {
      PretrainConfig cfg = tiny_config(data, net);
      if (net == "frnet") cfg.backbone["num_classes"] = 0;
      PretrainTask task(cfg);
      auto model = std::dynamic_pointer_cast<limoe::stages::PretrainModelImpl>(task.build_model());
      task.set_train_mode(*model);
      CHECK(model->backbone->is_training());
      CHECK_FALSE(model->image_encoder->is_training());
      limoe::stages::BatchPlan plan;
      plan.items = {{0, 1}, {1, 2}};
      const auto batch = task.make_batch(plan);
      const auto f = task.forward(*model, batch);
      REQUIRE(std::isfinite(f.loss.item<double>()));
      CHECK(f.kept > 20);
      f.loss.backward();
      double g = 0;
      for (const auto& p : model->backbone->parameters())
        if (p.grad().defined()) g += p.grad().abs().sum().item<double>();
      CHECK(g > 0);
      for (const auto& p : model->image_encoder->parameters()) CHECK_FALSE(p.grad().defined());
      const auto names = task.trainable_parameters(*model);
      for (const auto& [name, _] : names) CHECK(name.rfind("image_encoder.", 0) != 0);
    }
  }
}

TEST_CASE("stage 1 trainer: loss falls on the synthetic world and resume reproduces the next steps bitwise",
          "[stages][pretrain][resume]") {
  const fs::path data = limoe::test::synthetic_dataset(4, 5);
  const nlohmann::json ej = engine_json(8, 4);
  const auto dir_a = limoe::test::scratch_dir("s1_train_a");
  PretrainTask task_a(tiny_config(data, "minkunet34"));
  limoe::stages::Trainer a(task_a, engine(ej), limoe::test::quiet_run(dir_a, ej));
  auto rec_a = std::make_shared<limoe::test::LossRecorder>();
  a.add_hook(rec_a);
  a.train();
  REQUIRE(rec_a->loss.size() == 8);
  for (const auto& [step, l] : rec_a->loss) REQUIRE(std::isfinite(l));
  CHECK((rec_a->loss[7] + rec_a->loss[8]) < (rec_a->loss[1] + rec_a->loss[2]));
  // 4 scans x 1 camera: SLIC ran once per image over 4 epochs.
  CHECK(task_a.superpixel_cache().misses() == 4);
  CHECK(task_a.superpixel_cache().hits() == 12);

  const auto dir_b = limoe::test::scratch_dir("s1_train_b");
  PretrainTask task_b(tiny_config(data, "minkunet34"));
  auto opts = limoe::test::quiet_run(dir_b, ej);
  opts.resume = (dir_a / "checkpoints" / "step_00000004.ckpt").string();
  limoe::stages::Trainer b(task_b, engine(ej), opts);
  auto rec_b = std::make_shared<limoe::test::LossRecorder>();
  b.add_hook(rec_b);
  b.train();
  REQUIRE(rec_b->loss.size() == 4);
  for (int64_t s = 5; s <= 8; ++s) CHECK(rec_b->loss.at(s) == rec_a->loss.at(s));  // bitwise
}

TEST_CASE("stage 1 config: strict keys and clear errors", "[stages][pretrain][config]") {
  nlohmann::json j = {{"model", {{"backbone", {{"type", "minkunet34"}}}, {"image_encoder", limoe::test::tiny_image_encoder()}}},
                      {"data", {{"train", {{"root", "/nonexistent"}}}}},
                      {"pretrain", {{"temprature", 0.1}}}};
  {
    limoe::config::ConfigObject root(j, "", "cfg.json");
    CHECK_THROWS_WITH(PretrainConfig::read(root), Catch::Contains("cfg.json: pretrain.temprature: unknown key"));
  }
  j["pretrain"] = {{"loss_form", "symmetric"}};
  {
    limoe::config::ConfigObject root(j, "", "cfg.json");
    CHECK_THROWS_WITH(PretrainConfig::read(root), Catch::Contains("pretrain.loss_form"));
  }
  j["pretrain"] = {{"image", {{"flip", 2}}}};
  {
    limoe::config::ConfigObject root(j, "", "cfg.json");
    CHECK_THROWS_WITH(PretrainConfig::read(root), Catch::Contains("pretrain.image.flip"));
  }
  j["pretrain"] = nlohmann::json::object();
  j["data"]["train"]["percent"] = 0;
  {
    limoe::config::ConfigObject root(j, "", "cfg.json");
    CHECK_THROWS_WITH(PretrainConfig::read(root), Catch::Contains("data.train.percent"));
  }
  j["data"]["train"].erase("percent");
  limoe::config::ConfigObject root(j, "", "cfg.json");
  PretrainConfig c = PretrainConfig::read(root);
  CHECK_THROWS_WITH(PretrainTask(c), Catch::Contains("/nonexistent"));
}

// Not a check: where a stage-1 step spends its time (run by hand: stages_tests "[.s1bench]").
// LIMOE_S1BENCH_DATA names a synthetic dataset folder, LIMOE_S1BENCH_NET a net (default minkunet34-tiny).
TEST_CASE("stage 1 step breakdown", "[.s1bench]") {
  const char* data_env = std::getenv("LIMOE_S1BENCH_DATA");
  const char* net_env = std::getenv("LIMOE_S1BENCH_NET");
  const fs::path data = data_env ? fs::path(data_env) : limoe::test::synthetic_dataset(4, 5);
  const std::string net = net_env ? net_env : "minkunet34-tiny";
  nlohmann::json backbone = limoe::test::tiny_backbone(net);
  if (net.rfind("frnet", 0) == 0) backbone["num_classes"] = 0;
  nlohmann::json j = {{"model", {{"backbone", backbone},
                                 {"image_encoder", {{"type", "small_cnn"}, {"width", 0.5}, {"blocks", 2}, {"feature_dim", 64}}}}},
                      {"data", {{"train", {{"root", data.string()}, {"label_map", "synthetic"}}}}}};
  limoe::config::ConfigObject root(j, "", "bench");
  PretrainTask task(PretrainConfig::read(root));
  auto model = std::dynamic_pointer_cast<limoe::stages::PretrainModelImpl>(task.build_model());
  task.set_train_mode(*model);
  using clk = std::chrono::steady_clock;
  auto ms = [](clk::time_point a, clk::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  for (int rep = 0; rep < 3; ++rep) {
    limoe::stages::BatchPlan plan;
    plan.items = {{0, 1}, {1, 2}};
    const auto tr0 = clk::now();
    limoe::data::Scan raw = task.data().get(0);
    const auto tr1 = clk::now();
    limoe::stages::Rng rr(1);
    (void)limoe::stages::make_pretrain_item(raw, task.config().pairing, 0.5, task.config().augment,
                                            task.superpixel_cache(), rr);
    const auto tr2 = clk::now();
    WARN("read one scan " << ms(tr0, tr1) << " ms, its item " << ms(tr1, tr2) << " ms");
    const auto t0 = clk::now();
    const auto batch = task.make_batch(plan);
    const auto t1 = clk::now();
    auto out = model->backbone->forward(limoe::backbones::BackboneInput::from_batch(batch.scans));
    const auto t2 = clk::now();
    at::Tensor feats = model->head_3d->forward(out.voxel_feats.defined() ? out.voxel_feats : out.point_feats);
    at::Tensor img;
    {
      torch::NoGradGuard ng;
      img = model->image_encoder->forward(batch.tensors.at("images"));
    }
    const auto t3 = clk::now();
    at::Tensor q_all = model->head_2d->pool(img, batch.tensors.at("pixel_ids"),
                                            batch.tensors.at("num_superpixels").item<int64_t>());
    const auto t4 = clk::now();
    at::Tensor rows = out.voxel_feats.defined() ? out.point_to_voxel.index_select(0, batch.tensors.at("pair_points"))
                                                : batch.tensors.at("pair_points");
    auto pooled = limoe::stages::pool_superpixels(feats, rows, batch.tensors.at("pair_ids"), q_all);
    auto loss = limoe::stages::losses::contrastive_loss(pooled.k, pooled.q, 0.07);
    const auto t5 = clk::now();
    limoe::stages::losses::contrastive_loss(pooled.k.detach(), pooled.q, 0.07).backward({}, true);
    const auto t5b = clk::now();
    limoe::stages::losses::contrastive_loss(pooled.k, pooled.q.detach(), 0.07).backward();
    const auto t6 = clk::now();
    WARN("backward 2D side " << ms(t5, t5b) << " ms, 3D side " << ms(t5b, t6) << " ms");
    WARN(net << " views " << batch.tensors.at("images").size(0) << " points " << batch.scans.num_points()
             << " | batch " << ms(t0, t1) << " ms, backbone fwd " << ms(t1, t2) << ", encoder " << ms(t2, t3)
             << ", head2d+2D pooling " << ms(t3, t4) << ", pool+loss " << ms(t4, t5) << ", backward " << ms(t5, t6));
    model->zero_grad();
  }
}

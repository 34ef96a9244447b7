// TorchScript export: the scripted module's logits equal the native model's (max abs <= 1e-4) for
// each single-view net and SMS ensembles, on scans of sizes the export never saw (1, 37, 5000,
// the real nuScenes sweep); save/load round trip with metadata; input errors.
#include <torch/script.h>
#include <torch/torch.h>

#include <chrono>
#include <filesystem>
#include <limits>

#include "backbones/precision.h"
#include "backbones/registry.h"
#include "backbones/single_scan.h"
#include "limoe/config/config.h"
#include "limoe/data/nuscenes_reader.h"
#include "stages/export/export_model.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
namespace st = limoe::stages;
namespace bb = limoe::backbones;

constexpr double kTol = 1e-4;

nlohmann::json tiny_backbone(const std::string& file) {
  auto cfg = limoe::config::load_config(limoe::test::source_path("configs/_base_/models/" + file).string());
  return cfg["model"]["backbone"];
}

// Non-trivial eval-mode BatchNorms and gates: fresh modules have mean 0 / var 1 / zero gates,
// which would hide a missing or misplaced statistic.
void perturb(torch::nn::Module& m, uint64_t seed) {
  torch::manual_seed(static_cast<int64_t>(seed));
  torch::NoGradGuard no_grad;
  for (auto& b : m.named_buffers()) {
    const std::string& k = b.key();
    if (k.size() >= 12 && k.compare(k.size() - 12, 12, "running_mean") == 0) b.value().normal_(0, 0.2);
    if (k.size() >= 11 && k.compare(k.size() - 11, 11, "running_var") == 0) b.value().uniform_(0.5, 2.0);
  }
  for (auto& p : m.named_parameters()) {
    if (p.value().dim() == 1) p.value().add_(torch::randn_like(p.value()) * 0.2);
    const std::string& k = p.key();
    if (k.find("w_gate") != std::string::npos) p.value().normal_(0, 0.5);
  }
}

// A scan of n points: 70 % on a ground plane (so voxels have neighbours), the rest in a box.
at::Tensor make_scan(int64_t n, uint64_t seed) {
  auto gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  at::Tensor p = at::empty({n, 4});
  p.select(1, 0).uniform_(-25, 25, gen);
  p.select(1, 1).uniform_(-25, 25, gen);
  p.select(1, 2).uniform_(-3, 4, gen);
  p.select(1, 3).uniform_(0, 1, gen);
  const int64_t ground = n * 7 / 10;
  if (ground > 0) {
    p.slice(0, 0, ground).select(1, 0).uniform_(-8, 8, gen);
    p.slice(0, 0, ground).select(1, 1).uniform_(-8, 8, gen);
    p.slice(0, 0, ground).select(1, 2).fill_(-1.6);
  }
  return p;
}

at::Tensor nuscenes_scan() {
  return limoe::data::read_nuscenes_pcd_bin(
             limoe::test::fixture("mmdet3d/demo/data/nuscenes/"
                                  "n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin")
                 .string())
      .points;
}

at::Tensor run(torch::jit::Module& m, const at::Tensor& points) {
  torch::NoGradGuard no_grad;
  return m.forward({points}).toTensor();
}

std::vector<at::Tensor> test_scans() {
  return {make_scan(1, 11), make_scan(37, 12), make_scan(5000, 13), nuscenes_scan()};
}

// The exported logits equal `native` on every test scan; returns the largest difference seen.
template <typename F>
double compare_all(torch::jit::Module& m, F native, int64_t num_classes) {
  double worst = 0;
  for (const at::Tensor& pts : test_scans()) {
    INFO("scan of " << pts.size(0) << " points");
    at::Tensor ref;
    {
      torch::NoGradGuard no_grad;
      ref = native(bb::single_scan_input(pts));
    }
    at::Tensor got = run(m, pts);
    REQUIRE(got.sizes() == ref.sizes());
    REQUIRE(got.size(0) == pts.size(0));
    REQUIRE(got.size(1) == num_classes);
    REQUIRE(got.scalar_type() == at::kFloat);
    const double diff = (got - ref).abs().max().item<double>();
    CHECK(diff <= kTol);
    worst = std::max(worst, diff);
    // Logits must carry signal, or equality would prove little.
    if (pts.size(0) > 1) CHECK(ref.std().item<double>() > 1e-3);
  }
  return worst;
}

void check_single_view(const nlohmann::json& backbone, int64_t num_classes, uint64_t seed) {
  torch::manual_seed(static_cast<int64_t>(seed));
  st::SegmentationModel model(backbone, num_classes);
  perturb(*model, seed);
  model->eval();
  torch::jit::Module m = st::script_segmentation_model(*model, st::ExportInfo{});
  auto native = [&](const bb::BackboneInput& in) {
    return model->head->forward(model->backbone->forward(in).point_feats);
  };
  const double worst = compare_all(m, native, num_classes);
  WARN(backbone.value("type", std::string()) << ": max |exported - native| = " << worst);
  // The comparison can fail: shift one BatchNorm statistic deep in the native backbone (the export
  // keeps its copy) and the logits must now differ by more than the tolerance.
  std::string last;
  for (auto& b : model->backbone->named_buffers())
    if (b.key().find("running_mean") != std::string::npos && b.key().find("decode_head") == std::string::npos)
      last = b.key();  // FRNet's own decode head is not on the single-view path
  REQUIRE(!last.empty());
  {
    torch::NoGradGuard no_grad;
    model->backbone->named_buffers()[last].add_(1.0);
  }
  const at::Tensor pts = make_scan(5000, 13);
  at::Tensor shifted;
  {
    torch::NoGradGuard no_grad;
    shifted = native(bb::single_scan_input(pts));
  }
  INFO("shifted " << last);
  CHECK((run(m, pts) - shifted).abs().max().item<double>() > 10 * kTol);
}

st::SmsConfig sms_config(const std::vector<std::pair<std::string, std::string>>& nets, const std::string& strategy) {
  st::SmsConfig c;
  for (const auto& [name, file] : nets) {
    st::PartConfig p;
    p.name = name;
    p.backbone = tiny_backbone(file);
    c.nets.push_back(p);
  }
  c.moe = st::MoELayerOptions(1, static_cast<int64_t>(nets.size())).strategy(st::parse_mix_strategy(strategy));
  return c;
}

void check_sms(const st::SmsConfig& cfg, int64_t num_classes, uint64_t seed) {
  torch::manual_seed(static_cast<int64_t>(seed));
  st::SmsModel model(cfg, num_classes, false);
  perturb(*model, seed);
  model->eval();
  torch::jit::Module m = st::script_sms_model(*model, st::ExportInfo{});
  auto native = [&](const bb::BackboneInput& in) {
    std::vector<torch::Tensor> logits;
    for (auto& net : model->nets) logits.push_back(net->forward(in).logits);
    return model->moe->forward(logits).fused;
  };
  const double worst = compare_all(m, native, num_classes);
  WARN("sms: max |exported - native| = " << worst);
}

}  // namespace

TEST_CASE("export: MinkUNet-34 (tiny) + head equals native on unseen sizes", "[export][minkunet]") {
  check_single_view(tiny_backbone("minkunet34-tiny.json"), 6, 1);
}

TEST_CASE("export: MinkUNet-34 with cubic voxels and first-point features", "[export][minkunet]") {
  nlohmann::json b = tiny_backbone("minkunet34-tiny.json");
  b["voxel"] = {{"type", "cubic"}, {"size", {0.2, 0.2, 0.2}}, {"feature", "first"}};
  check_single_view(b, 4, 2);
}

TEST_CASE("export: SPVCNN (tiny) + head equals native on unseen sizes", "[export][spvcnn]") {
  check_single_view(tiny_backbone("spvcnn34-tiny.json"), 5, 3);
}

TEST_CASE("export: SPVCNN with the point branch on raw points", "[export][spvcnn]") {
  nlohmann::json b = tiny_backbone("spvcnn34-tiny.json");
  b["point_branch"] = "points";
  check_single_view(b, 5, 4);
}

TEST_CASE("export: FRNet (tiny) + head equals native on unseen sizes", "[export][frnet]") {
  check_single_view(tiny_backbone("frnet-tiny.json"), 7, 5);
}

TEST_CASE("export: SMS ensemble of FRNet, MinkUNet, SPVCNN + MoE equals native", "[export][sms]") {
  check_sms(sms_config({{"range", "frnet-tiny.json"}, {"voxel", "minkunet34-tiny.json"}, {"point", "spvcnn34-tiny.json"}},
                       "moe"),
            5, 6);
}

TEST_CASE("export: SMS with two nets and the concat / average strategies", "[export][sms]") {
  for (const std::string s : {"concat", "average", "add"}) {
    INFO("strategy " << s);
    check_sms(sms_config({{"voxel", "minkunet34-tiny.json"}, {"range", "frnet-tiny.json"}}, s), 4, 7);
  }
}

TEST_CASE("export: bf16 SMS ensemble stores bf16 weights and follows the native bf16 model", "[export][sms][bf16]") {
  if (!bb::bf16_unavailable_reason().empty()) {
    WARN("skipped: " << bb::bf16_unavailable_reason());
    return;
  }
  torch::manual_seed(8);
  st::SmsModel model(sms_config({{"range", "frnet-tiny.json"}, {"voxel", "minkunet34-tiny.json"},
                                 {"point", "spvcnn34-tiny.json"}},
                                "moe"),
                     5, false);
  perturb(*model, 8);
  model->eval();
  auto native = [&](const bb::BackboneInput& in) {
    torch::NoGradGuard no_grad;
    std::vector<torch::Tensor> logits;
    for (auto& net : model->nets) logits.push_back(net->forward(in).logits);
    return model->moe->forward(logits).fused;
  };
  const std::vector<at::Tensor> scans{make_scan(5000, 13), nuscenes_scan()};
  std::vector<at::Tensor> fp32;
  for (const auto& pts : scans) fp32.push_back(native(bb::single_scan_input(pts)));
  for (auto& net : model->nets) bb::apply_precision(*net, bb::Precision::kBFloat16, "test");
  st::ExportInfo info;
  info.precision = "bf16";
  torch::jit::Module m = st::script_sms_model(*model, info);
  CHECK(st::export_metadata(m)["precision"] == "bf16");
  int64_t bf16_tensors = 0;
  for (const auto& p : m.parameters()) bf16_tensors += p.scalar_type() == at::kBFloat16;
  CHECK(bf16_tensors > 20);
  for (size_t i = 0; i < scans.size(); ++i) {
    const at::Tensor ref = native(bb::single_scan_input(scans[i]));
    const at::Tensor got = run(m, scans[i]);
    REQUIRE(got.sizes() == ref.sizes());
    REQUIRE(got.scalar_type() == at::kFloat);
    // Same kernels and casts; only the BatchNorm arithmetic differs (in place vs
    // torch.batch_norm), which can move a bf16 rounding.
    const double agree = got.argmax(1).eq(ref.argmax(1)).to(at::kDouble).mean().item<double>();
    const double scale = ref.abs().max().item<double>();
    INFO(scans[i].size(0) << " points: agreement " << agree << ", max diff " << (got - ref).abs().max().item<double>()
                          << " of " << scale);
    CHECK(agree >= 0.99);
    CHECK((got - ref).abs().max().item<double>() <= 0.05 * scale);
    CHECK(!at::equal(ref, fp32[i]));  // the native model really runs bf16 now
  }
}

TEST_CASE("export: saved file reloads with metadata and the same logits", "[export][io]") {
  torch::manual_seed(8);
  st::SegmentationModel model(tiny_backbone("minkunet34-tiny.json"), 3);
  perturb(*model, 8);
  st::ExportInfo info;
  info.stage = "finetune";
  info.source = "in-test";
  info.class_names = {"road", "car", "tree"};
  info.config = {{"model", {{"backbone", tiny_backbone("minkunet34-tiny.json")}}}};
  torch::jit::Module m = st::script_segmentation_model(*model, info);
  const fs::path dir = limoe::test::scratch_dir("export_io");
  const std::string path = (dir / "sub" / "model.pt").string();
  st::save_exported(m, path);
  CHECK(fs::exists(path));
  CHECK_FALSE(fs::exists(path + ".tmp"));

  torch::jit::ExtraFilesMap extra{{st::kExportMetadataFile, ""}};
  torch::jit::Module loaded = torch::jit::load(path, c10::nullopt, extra);
  const auto meta = nlohmann::json::parse(extra[st::kExportMetadataFile]);
  CHECK(meta["num_classes"] == 3);
  CHECK(meta["class_names"] == nlohmann::json({"road", "car", "tree"}));
  CHECK(meta["stage"] == "finetune");
  CHECK(meta["nets"][0]["type"] == "minkunet34");
  CHECK(meta["nets"][0]["voxel"]["type"] == "cylindrical");
  CHECK(meta["config"]["model"]["backbone"]["width"] == 0.25);
  CHECK(!meta["library_version"].get<std::string>().empty());
  CHECK(loaded.attr("num_classes").toInt() == 3);
  CHECK(loaded.attr("class_names").toListRef().size() == 3);
  CHECK(st::export_metadata(loaded) == meta);

  const at::Tensor pts = make_scan(333, 21);
  at::Tensor a = run(m, pts), b = run(loaded, pts);
  CHECK(at::equal(a, b));
  // The weights were copied: changing the native model does not change the export.
  {
    torch::NoGradGuard no_grad;
    model->head->weight.add_(1.0);
  }
  CHECK(at::equal(run(loaded, pts), a));
  fs::remove_all(dir);
}

TEST_CASE("export: bad inputs raise errors that name the problem", "[export][errors]") {
  torch::manual_seed(9);
  st::SegmentationModel model(tiny_backbone("minkunet34-tiny.json"), 3);
  torch::jit::Module m = st::script_segmentation_model(*model, st::ExportInfo{});
  CHECK_THROWS_WITH(run(m, at::zeros({5, 3})), Catch::Contains("[N, 4]"));
  CHECK_THROWS_WITH(run(m, at::zeros({5, 4}, at::kDouble)), Catch::Contains("float32"));
  CHECK_THROWS_WITH(run(m, at::zeros({0, 4})), Catch::Contains("no points"));
  at::Tensor nan = make_scan(10, 3);
  nan[4][1] = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH(run(m, nan), Catch::Contains("NaN"));
  // A head-less backbone cannot give logits.
  auto headless = bb::build_backbone(tiny_backbone("minkunet34-tiny.json"));
  CHECK_THROWS_WITH(st::script_backbone_logits(*headless, st::ExportInfo{}), Catch::Contains("no head"));
}

// Not run by ctest (hidden tag): export time and exported vs native inference time on the real
// nuScenes sweep, tiny and paper width. Run: stages_tests "[.export-bench]"
TEST_CASE("export: timing on the nuScenes sweep (tiny and paper width)", "[.export-bench]") {
  const at::Tensor pts = nuscenes_scan();
  for (const std::string width : {"-tiny", ""}) {
    for (const std::string net : {"minkunet34", "spvcnn34", "frnet"}) {
      torch::manual_seed(1);
      st::SegmentationModel model(tiny_backbone(net + width + ".json"), 16);
      model->eval();
      auto t0 = std::chrono::steady_clock::now();
      torch::jit::Module m = st::script_segmentation_model(*model, st::ExportInfo{});
      const double export_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      auto time_ms = [](auto f) {
        f();  // warm-up (allocations, lazy init)
        double best = 1e30;
        for (int r = 0; r < 3; ++r) {
          auto a = std::chrono::steady_clock::now();
          f();
          best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
        }
        return best;
      };
      torch::NoGradGuard no_grad;
      at::Tensor ref, got;
      const double native_ms = time_ms([&] { ref = model->head->forward(model->backbone->forward(bb::single_scan_input(pts)).point_feats); });
      const double script_ms = time_ms([&] { got = m.forward({pts}).toTensor(); });
      WARN(net << (width.empty() ? " (paper)" : " (tiny)") << ": export " << export_s << " s, native " << native_ms
                << " ms, exported " << script_ms << " ms, max|diff| " << (got - ref).abs().max().item<double>());
    }
  }
}

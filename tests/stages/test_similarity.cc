// Feature-similarity maps (analyze --similarity): cosine similarity against hand values and an
// explicit double loop, the query rules, and the whole run on the mixture dataset for a stage-1,
// a CML and a probe checkpoint (files, picture sizes, the query's similarity 1, bad inputs).
#include <ATen/ATen.h>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "limoe/data/dataset.h"
#include "limoe/io/strings.h"
#include "stages/analysis/feature_sources.h"
#include "stages/analysis/similarity_maps.h"
#include "stages/cml/cml_task.h"
#include "stages/engine/checkpoint.h"
#include "stages/pretrain/pretrain_task.h"
#include "tests/stages/eval_fixtures.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
namespace an = limoe::stages::analysis;
namespace fs = std::filesystem;

// `model`'s random weights saved as a checkpoint of `stage` with config `j`.
std::string save_random_checkpoint(const torch::nn::Module& model, const nlohmann::json& j, const std::string& stage,
                                   const std::string& file) {
  limoe::stages::Checkpoint c;
  c.config = j.dump();
  c.model = limoe::stages::module_state(model);
  c.extra["stage"] = stage;
  const fs::path p = limoe::test::scratch_dir("similarity_ckpts") / file;
  limoe::stages::save_checkpoint(p.string(), c);
  return p.string();
}

// A random-weight stage-1 checkpoint (16-D embeddings, 64 x 128 images) over the mixture dataset.
std::string similarity_stage1_checkpoint() {
  static const std::string path = [] {
    nlohmann::json j = {{"model", {{"backbone", limoe::test::tiny_backbone("minkunet34-tiny")},
                                   {"image_encoder", limoe::test::tiny_image_encoder()},
                                   {"embed_dim", 16}}},
                        {"data", {{"train", {{"root", limoe::test::mixture_dataset().string()}}}}},
                        {"pretrain", {{"image", {{"height", 64}, {"width", 128}}}}}};
    const auto cfg = limoe::test::read_stage_config<limoe::stages::PretrainConfig>(j);
    torch::manual_seed(3);
    limoe::stages::PretrainModelImpl model(cfg.backbone, cfg.image_encoder, cfg.embed_dim);
    return save_random_checkpoint(model, j, "pretrain", "stage1.ckpt");
  }();
  return path;
}

std::string similarity_cml_checkpoint() {
  static const std::string path = [] {
    const nlohmann::json j = limoe::test::with_engine(limoe::test::tiny_cml_config({"range", "voxel"}), 1, 0.01);
    const auto cfg = limoe::test::read_stage_config<limoe::stages::CmlConfig>(j);
    limoe::stages::CmlModelImpl model(cfg, /*load_weights=*/false);
    return save_random_checkpoint(model, j, "cml", "cml.ckpt");
  }();
  return path;
}

std::unique_ptr<limoe::data::Dataset> open_similarity_data(const std::string& root) {
  limoe::data::DatasetSpec spec;
  spec.root = root;
  spec.label_map = "synthetic";
  return limoe::data::open_dataset(spec);
}

cv::Size png_size(const std::string& path) {
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  REQUIRE_FALSE(m.empty());
  return m.size();
}

}  // namespace

TEST_CASE("cosine_similarity_to: hand values, an explicit loop, pixel maps", "[stages][similarity]") {
  // Rows (1, 0), (0, 2), (-3, 0), (1, 1), (0, 0) against row 0: 1, 0, -1, 1/sqrt(2), 0 (zero row: eps).
  const at::Tensor f = at::tensor({1.0f, 0.0f, 0.0f, 2.0f, -3.0f, 0.0f, 1.0f, 1.0f, 0.0f, 0.0f}).view({5, 2});
  const at::Tensor s = an::cosine_similarity_to(f, 0);
  const std::vector<double> want{1.0, 0.0, -1.0, 1.0 / std::sqrt(2.0), 0.0};
  for (int64_t i = 0; i < 5; ++i) CHECK(s[i].item<double>() == Approx(want[static_cast<size_t>(i)]).margin(1e-7));

  torch::manual_seed(0);
  const at::Tensor g = at::randn({40, 7});
  const at::Tensor sg = an::cosine_similarity_to(g, 13);
  const auto a = g.to(at::kDouble);
  for (int64_t i = 0; i < 40; ++i) {
    double dot = 0, ni = 0, nq = 0;
    for (int64_t d = 0; d < 7; ++d) {
      const double x = a[i][d].item<double>(), y = a[13][d].item<double>();
      dot += x * y, ni += x * x, nq += y * y;
    }
    CHECK(sg[i].item<double>() == Approx(dot / std::sqrt(ni * nq)).margin(1e-6));
  }
  CHECK(sg[13].item<double>() == Approx(1.0).margin(1e-7));
  // Pixels [D, H, W]: pixel (r, c) is column r * W + c of the rows above, transposed.
  const at::Tensor pix = g.slice(0, 0, 12).t().reshape({7, 3, 4});
  const at::Tensor sp = an::cosine_similarity_to_vector(pix, g[13]);
  REQUIRE(sp.sizes() == at::IntArrayRef({3, 4}));
  CHECK(sp[2][1].item<double>() == Approx(sg[9].item<double>()).margin(1e-6));
  CHECK_THROWS_WITH(an::cosine_similarity_to(f, 5), Catch::Contains("query 5 outside [0, 5)"));
  CHECK_THROWS_WITH(an::cosine_similarity_to_vector(f, at::ones({3})), Catch::Contains("3"));
}

TEST_CASE("choose_query: --query, --query-xyz, the camera-centre and ahead rules", "[stages][similarity]") {
  limoe::data::Scan s;
  s.source = "hand";
  s.points = at::tensor({0.0f, 5.0f, 0.0f, 0.0f, 9.0f, 0.5f, 0.0f, 0.0f, -4.0f, 0.0f, 1.0f, 0.0f}).view({3, 4});
  CHECK(an::choose_query(s, 2, std::nullopt).index == 2);
  CHECK_THROWS_WITH(an::choose_query(s, 3, std::nullopt), Catch::Contains("--query 3") && Catch::Contains("3 points"));
  CHECK(an::choose_query(s, -1, std::array<double, 3>{-3.0, 0.0, 0.0}).index == 2);
  const an::QueryChoice ahead = an::choose_query(s, -1, std::nullopt);  // no camera: nearest (10, 0, 0)
  CHECK(ahead.index == 1);
  CHECK(ahead.rule == "nearest (10, 0, 0)");

  // With the mixture dataset's camera: the chosen point projects nearest the image centre, by the
  // pinhole model computed here from K and lidar_to_cam.
  const auto ds = open_similarity_data(limoe::test::mixture_dataset().string());
  const limoe::data::Scan scan = ds->get(0);
  REQUIRE_FALSE(scan.cameras.empty());
  const an::QueryChoice q = an::choose_query(scan, -1, std::nullopt);
  CHECK(limoe::io::starts_with(q.rule, "camera centre"));
  const auto& cam = scan.cameras[0];
  const auto project = [&](int64_t i, double& u, double& v) {
    double x[4] = {scan.points[i][0].item<double>(), scan.points[i][1].item<double>(), scan.points[i][2].item<double>(), 1};
    double c[3];
    for (int r = 0; r < 3; ++r) c[r] = cam.lidar_to_cam[4 * r] * x[0] + cam.lidar_to_cam[4 * r + 1] * x[1] +
                                       cam.lidar_to_cam[4 * r + 2] * x[2] + cam.lidar_to_cam[4 * r + 3];
    if (c[2] <= 1.0) return false;
    u = (cam.intrinsics[0] * c[0] + cam.intrinsics[1] * c[1] + cam.intrinsics[2] * c[2]) / c[2];
    v = (cam.intrinsics[3] * c[0] + cam.intrinsics[4] * c[1] + cam.intrinsics[5] * c[2]) / c[2];
    return u > 0 && u < cam.width - 1 && v > 0 && v < cam.height - 1;
  };
  double uq = 0, vq = 0;
  REQUIRE(project(q.index, uq, vq));
  const double dq = std::hypot(std::round(uq) - 0.5 * cam.width, std::round(vq) - 0.5 * cam.height);
  for (int64_t i = 0; i < scan.num_points(); ++i) {
    double u = 0, v = 0;
    if (project(i, u, v)) {
      if (std::hypot(std::round(u) - 0.5 * cam.width, std::round(v) - 0.5 * cam.height) < dq - 1e-9) FAIL("point " << i << " is nearer the centre");
    }
  }
}

TEST_CASE("write_similarity_maps: stage 1, CML (+ --image-encoder), probe on one scan", "[stages][similarity]") {
  an::SimilarityOptions o;
  o.checkpoints = {similarity_stage1_checkpoint(), similarity_cml_checkpoint(), limoe::test::tiny_probe_on_mixture().path};
  o.image_encoder = similarity_stage1_checkpoint();
  o.input = limoe::test::mixture_dataset().string();
  o.label_map = "synthetic";
  o.scan = 1;
  o.bev.range = 20;
  o.bev.resolution = 0.2;
  o.range.width = 120;
  o.out_dir = (limoe::test::scratch_dir("similarity_maps") / "out").string();
  fs::remove_all(o.out_dir);
  const an::SimilarityResult r = an::write_similarity_maps(o);
  const auto& cks = r.index["checkpoints"];
  REQUIRE(cks.size() == 3);
  CHECK(cks[0]["stage"] == "pretrain");
  CHECK(cks[1]["stage"] == "cml");
  CHECK(cks[2]["stage"] == "probe");
  const fs::path out(o.out_dir);
  for (const std::string stem : {"1-pretrain-minkunet34", "2-cml-voxel-minkunet34", "3-probe-minkunet34"}) {
    CHECK(png_size((out / (stem + "_bev.png")).string()) == cv::Size(200, 200));
    CHECK(png_size((out / (stem + "_range.png")).string()) == cv::Size(120, 32 * 4));
  }
  // Image maps at the teacher's network size (stage 1: its own encoder; CML: --image-encoder).
  for (const auto* k : {&cks[0], &cks[1]}) {
    const auto& imgs = (*k)["sources"][0]["images"];
    REQUIRE(imgs.size() == 1);
    for (const auto& [cam, v] : imgs.items()) CHECK(png_size((out / v["file"].get<std::string>()).string()) == cv::Size(128, 64));
  }
  CHECK(cks[2]["sources"][0]["images"].empty());
  CHECK(cks[2]["sources"][0]["images_note"].get<std::string>().find("backbone features") != std::string::npos);
  for (const auto& k : cks) {
    const auto& sim = k["sources"][0]["similarity"];
    CHECK(sim["query"].get<double>() == Approx(1.0).margin(1e-5));
    CHECK(sim["max"].get<double>() <= 1.0 + 1e-5);
    CHECK(sim["min"].get<double>() >= -1.0 - 1e-5);
  }
  CHECK(fs::exists(out / "similarity.json"));
  CHECK(fs::exists(out / "similarity.md"));
  CHECK(r.files.size() == 3 * 2 + 2 + 2);

  // Bad inputs: a query past the end, --image-encoder without camera images, not a checkpoint.
  an::SimilarityOptions bad = o;
  bad.query = 1000000;
  CHECK_THROWS_WITH(an::write_similarity_maps(bad), Catch::Contains("--query 1000000") && Catch::Contains("points"));
  const fs::path scan_file = limoe::test::scratch_dir("similarity_maps") / "one.bin";
  {
    const limoe::data::Scan s = open_similarity_data(o.input)->get(0);
    std::ofstream f(scan_file, std::ios::binary);
    const at::Tensor p = s.points.contiguous();
    f.write(reinterpret_cast<const char*>(p.data_ptr<float>()), static_cast<std::streamsize>(p.numel() * 4));
  }
  bad = o;
  bad.input = scan_file.string();
  bad.scan = 0;  // the file holds one scan
  CHECK_THROWS_WITH(an::write_similarity_maps(bad), Catch::Contains("--image-encoder") && Catch::Contains("no camera images"));
  bad = o;
  bad.image_encoder = limoe::test::tiny_probe_on_mixture().path;
  CHECK_THROWS_WITH(an::write_similarity_maps(bad), Catch::Contains("needs a stage-1 (pretrain) checkpoint"));
  bad = o;
  bad.checkpoints = {scan_file.string()};
  CHECK_THROWS_WITH(an::write_similarity_maps(bad), Catch::Contains(scan_file.string()));
}

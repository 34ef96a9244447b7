// infer --submission on synthetic nuScenes / SemanticKITTI layouts: every file read back against
// the model's argmax and the class map (names from the tables read here, uint8 ids 1..16, one per
// keyframe point, submission.json keys); bad input (classes, map, layout, scan folder) names the file.
#include <torch/torch.h>

#include <algorithm>
#include <cstdint>
#include <map>
#include <filesystem>
#include <fstream>
#include <set>
#include <vector>

#include <nlohmann/json.hpp>

#include "limoe/data/label_map.h"
#include "limoe/data/synthetic/world.h"
#include "limoe/io/atomic_file.h"
#include "stages/eval/predict.h"
#include "tests/support/fixtures.h"
#include "tests/support/small_world.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;

// Logits of a fixed linear function of x, y, z, intensity: many classes win somewhere.
at::Tensor submission_fake_logits(const at::Tensor& points, int64_t classes) {
  const at::Tensor w = torch::arange(4 * classes, torch::kFloat).reshape({4, classes}).sin();
  return points.matmul(w);
}

limoe::stages::LoadedSegmentor submission_fake_model() {
  limoe::stages::LoadedSegmentor m;
  m.path = "fake_synthetic.ckpt";
  auto lm = std::make_shared<const limoe::data::LabelMap>(limoe::data::LabelMap::load("synthetic"));
  m.label_map = lm;
  m.class_names = lm->class_names;
  m.num_classes = lm->num_classes();
  m.logits = [c = m.num_classes](const limoe::backbones::BackboneInput& in) { return submission_fake_logits(in.points, c); };
  return m;
}

const fs::path& synthetic_nuscenes_root() {
  static const fs::path root = [] {
    return limoe::test::SmallWorld().azimuth_steps(240).cameras(1).write_nuscenes(
        limoe::test::scratch_dir("submission_nuscenes_data"), 3);
  }();
  return root;
}

// infer options writing a `format` submission of the dataset `input` into a fresh scratch folder `out_name`.
limoe::stages::InferOptions submission_options(const fs::path& input, const std::string& out_name, const std::string& format) {
  limoe::stages::InferOptions o;
  o.input = input.string();
  o.output = limoe::test::scratch_dir(out_name).string();
  o.submission.format = format;
  return o;
}

std::vector<char> submission_read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace

TEST_CASE("infer --submission nuscenes: names, uint8 ids 1..16 = argmax through the class map, counts, json",
          "[stages][eval][submission]") {
  const auto model = submission_fake_model();
  const fs::path root = synthetic_nuscenes_root();
  limoe::stages::InferOptions o = submission_options(root, "submission_nuscenes_out", "nuscenes");
  const fs::path out = o.output;
  o.submission.split = "test";
  o.submission.class_map = limoe::test::source_path("configs/submission/synthetic_to_nuscenes.json").string();
  o.submission.use_camera = true;  // a non-default flag reaches the json
  const auto summary = limoe::stages::run_inference(model, o);
  REQUIRE(summary.scans.size() == 3);

  // The devkit's names, from the tables read here: one file per LIDAR_TOP keyframe sample_data.
  const auto sd = nlohmann::json::parse(limoe::io::read_file((root / "v1.0-mini" / "sample_data.json").string()));
  std::map<std::string, fs::path> lidar_of;  // token -> .pcd.bin
  for (const auto& r : sd)
    if (r["is_key_frame"].get<bool>() && r["filename"].get<std::string>().find("LIDAR_TOP") != std::string::npos)
      lidar_of[r["token"].get<std::string>()] = root / r["filename"].get<std::string>();
  REQUIRE(lidar_of.size() == 3);
  std::set<std::string> written, expected;
  for (const auto& e : fs::directory_iterator(out / "lidarseg" / "test")) written.insert(e.path().filename().string());
  for (const auto& [token, _] : lidar_of) expected.insert(token + "_lidarseg.bin");
  CHECK(written == expected);

  // The class map read here: synthetic class -> devkit id (its list order + 1).
  const std::vector<std::string> devkit = {"barrier", "bicycle", "bus", "car", "construction_vehicle", "motorcycle",
                                           "pedestrian", "traffic_cone", "trailer", "truck", "driveable_surface",
                                           "other_flat", "sidewalk", "terrain", "manmade", "vegetation"};
  const auto map = nlohmann::json::parse(limoe::io::read_file(o.submission.class_map));
  std::vector<int> id_of_class;
  for (const auto& c : model.class_names) {
    const auto it = std::find(devkit.begin(), devkit.end(), map.at(c).get<std::string>());
    REQUIRE(it != devkit.end());
    id_of_class.push_back(static_cast<int>(it - devkit.begin()) + 1);
  }
  std::set<int> seen;
  for (const auto& [token, lidar] : lidar_of) {
    INFO(token);
    const std::vector<char> raw = submission_read_bytes(lidar);
    REQUIRE(raw.size() % 20 == 0);
    const int64_t n = static_cast<int64_t>(raw.size() / 20);
    at::Tensor pts = torch::from_blob(const_cast<char*>(raw.data()), {n, 5}, torch::kFloat).slice(1, 0, 4).clone();
    const at::Tensor pred = submission_fake_logits(pts, model.num_classes).argmax(1);
    const std::vector<char> bin = submission_read_bytes(out / "lidarseg" / "test" / (token + "_lidarseg.bin"));
    REQUIRE(static_cast<int64_t>(bin.size()) == n);  // one uint8 per keyframe point
    int64_t wrong = 0;
    for (int64_t i = 0; i < n; ++i) {
      const int v = static_cast<unsigned char>(bin[static_cast<size_t>(i)]);
      CHECK((v >= 1 && v <= 16));
      seen.insert(v);
      wrong += v != id_of_class[static_cast<size_t>(pred[i].item<int64_t>())];
    }
    CHECK(wrong == 0);
  }
  CHECK(seen.size() >= 3);  // the fake model really predicts several classes

  const auto meta = nlohmann::json::parse(limoe::io::read_file((out / "test" / "submission.json").string()));
  REQUIRE(meta.size() == 1);
  REQUIRE(meta["meta"].size() == 5);
  for (const char* k : {"use_camera", "use_lidar", "use_radar", "use_map", "use_external"}) CHECK(meta["meta"][k].is_boolean());
  CHECK(meta["meta"]["use_camera"] == true);
  CHECK(meta["meta"]["use_lidar"] == true);
  CHECK(meta["meta"]["use_external"] == false);
}

TEST_CASE("infer --submission: bad classes, map, layout and input name the file", "[stages][eval][submission]") {
  const auto model = submission_fake_model();
  const fs::path root = synthetic_nuscenes_root();
  limoe::stages::InferOptions o = submission_options(root, "submission_errors_out", "nuscenes");
  const fs::path out = o.output;
  // 15 synthetic classes without a map: not the 16 nuScenes classes.
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o),
                    Catch::Contains("fake_synthetic.ckpt") && Catch::Contains("16 nuScenes classes"));
  // A map that leaves a class out, and one naming a class nuScenes does not have.
  const fs::path partial = out / "partial.json";
  limoe::io::write_text_atomically(partial.string(), R"({"road": "driveable_surface"})");
  o.submission.class_map = partial.string();
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains(partial.string()) && Catch::Contains("sidewalk"));
  auto full = nlohmann::json::parse(
      limoe::io::read_file(limoe::test::source_path("configs/submission/synthetic_to_nuscenes.json").string()));
  full["car"] = "spaceship";
  limoe::io::write_text_atomically(partial.string(), full.dump());
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains(partial.string()) && Catch::Contains("spaceship"));
  o.submission.class_map = limoe::test::source_path("configs/submission/synthetic_to_nuscenes.json").string();
  // A SemanticKITTI root and a folder of scans are no nuScenes dataset.
  const fs::path kitti = limoe::test::scratch_dir("submission_kitti_data");
  auto so = limoe::data::SyntheticOptions::from_preset("kitti-like");
  so.azimuth_steps = 120;
  so.num_cameras = 0;
  limoe::data::write_kitti_layout(so, kitti.string(), 1);
  o.input = kitti.string();
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains(kitti.string()) && Catch::Contains("nuScenes-layout"));
  o.input = (kitti / "sequences" / "00" / "velodyne").string();
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains(o.input) && Catch::Contains("dataset root"));
  // semantickitti on a nuScenes root; --ply with a nuScenes submission; bad --tta.
  o.input = root.string();
  o.submission.format = "semantickitti";
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains(root.string()) && Catch::Contains("SemanticKITTI"));
  o.submission.format = "nuscenes";
  o.ply = true;
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains("--ply"));
  o.ply = false;
  o.tta = 0;
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains("--tta 0"));
  o.tta = 1;
  o.submission.format = "zip";
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains("--submission 'zip'"));
}

TEST_CASE("infer --submission semantickitti: sequences/SS/predictions/NNNNNN.label, raw ids that map back to the argmax",
          "[stages][eval][submission]") {
  const auto model = submission_fake_model();
  const fs::path kitti = limoe::test::scratch_dir("submission_kitti_layout");
  limoe::data::write_kitti_layout(limoe::test::SmallWorld("kitti-like").azimuth_steps(120).options(), kitti.string(), 2,
                                  "08");
  const limoe::stages::InferOptions o = submission_options(kitti, "submission_kitti_out", "semantickitti");
  const fs::path out = o.output;
  limoe::stages::run_inference(model, o);
  for (const char* frame : {"000000", "000001"}) {
    INFO(frame);
    const std::vector<char> scan = submission_read_bytes(kitti / "sequences" / "08" / "velodyne" / (std::string(frame) + ".bin"));
    const int64_t n = static_cast<int64_t>(scan.size() / 16);
    at::Tensor pts = torch::from_blob(const_cast<char*>(scan.data()), {n, 4}, torch::kFloat).clone();
    const at::Tensor pred = submission_fake_logits(pts, model.num_classes).argmax(1);
    const std::vector<char> label = submission_read_bytes(out / "sequences" / "08" / "predictions" / (std::string(frame) + ".label"));
    REQUIRE(static_cast<int64_t>(label.size()) == 4 * n);
    at::Tensor raw = torch::from_blob(const_cast<char*>(label.data()), {n}, torch::kInt32).to(torch::kLong);
    CHECK(model.label_map->map(raw, "label").equal(pred));
  }
}

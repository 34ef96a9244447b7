// The evaluation runner: JSON and table from a confusion matrix of hand-made counts; a trained
// probe evaluated on the synthetic world equals counts made here from its logits; the robustness
// run over a corrupted copy against CE/RR recomputed from the per-set mIoUs; infer's .label files
// equal the argmax; bad input (class count, truncated scan, label count) names the file.
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"
#include "limoe/corrupt/corrupt_dataset.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/prediction_files.h"
#include "stages/eval/evaluate.h"
#include "stages/eval/predict.h"
#include "stages/eval/segmentor.h"
#include "stages/probe/segmentation_task.h"
#include "tests/stages/eval_fixtures.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;

// A probe of a tiny MinkUNet trained 2 steps on mixture_dataset() (tests/stages/eval_fixtures.h).
const limoe::stages::LoadedSegmentor& probe_model() { return limoe::test::tiny_probe_on_mixture(); }

limoe::stages::EvalData mixture_data() {
  limoe::stages::EvalData d;
  d.spec.root = limoe::test::mixture_dataset().string();
  d.spec.label_map = "synthetic";
  return d;
}

// A copy of mixture_dataset() (scans + labels, no calibration needed without cameras).
fs::path copy_dataset(const std::string& name) {
  const fs::path dst = limoe::test::scratch_dir(name);
  fs::copy(limoe::test::mixture_dataset(), dst, fs::copy_options::recursive);
  return dst;
}

}  // namespace

TEST_CASE("EvalResult: per-class counts, IoU, mIoU, accuracy and the confusion matrix from hand counts", "[stages][eval]") {
  limoe::stages::EvalResult r;
  r.confusion = limoe::metrics::ConfusionMatrix(3);
  r.class_names = {"a", "b", "c"};
  r.scans = 2;
  r.seconds = 4;
  // target a: 3 right, 1 as b; target b: 2 right, 2 as c; target c never; 2 ignored points.
  r.confusion.update(at::tensor({0, 0, 0, 1, 1, 1, 2, 2, 0, 1}, at::kLong), at::tensor({0, 0, 0, 0, 1, 1, 1, 1, 3, 3}, at::kLong));
  const nlohmann::json j = r.to_json();
  CHECK(j["confusion"] == nlohmann::json({{3, 1, 0}, {0, 2, 2}, {0, 0, 0}}));
  // a: TP 3, FP 0, FN 1 -> 3/4; b: TP 2, FP 1, FN 2 -> 2/5; c: TP 0, FP 2, FN 0 -> 0.
  CHECK(j["per_class"][0] == nlohmann::json({{"class", "a"}, {"iou", 75.0}, {"acc", 75.0}, {"tp", 3}, {"fp", 0}, {"fn", 1}, {"points", 4}}));
  CHECK(j["per_class"][1]["iou"].get<double>() == Approx(40.0));
  CHECK(j["per_class"][1]["fp"] == 1);
  CHECK(j["per_class"][1]["fn"] == 2);
  CHECK(j["per_class"][2]["iou"].get<double>() == 0.0);
  CHECK(j["per_class"][2]["fp"] == 2);
  CHECK(j["miou"].get<double>() == Approx((75.0 + 40.0 + 0.0) / 3));
  CHECK(j["accuracy"].get<double>() == Approx(100.0 * 5 / 8));
  // accuracy per class: a 3/4, b 2/4, c no ground truth (null, left out of mAcc).
  CHECK(j["acc"]["b"].get<double>() == Approx(50.0));
  CHECK(j["acc"]["c"].is_null());
  CHECK(j["per_class"][2]["acc"].is_null());
  CHECK(j["macc"].get<double>() == Approx(62.5));
  CHECK(j["points"] == 8);
  CHECK(j["scans_per_second"].get<double>() == Approx(0.5));
  const std::string table = limoe::stages::format_eval_table(r, true);
  CHECK(table.find("75.00") != std::string::npos);
  CHECK(table.find("38.33") != std::string::npos);  // mIoU
  CHECK(table.find("62.50") != std::string::npos);  // accuracy (and mAcc: 3/4 and 2/4 by class)
  CHECK(table.find("mAcc") != std::string::npos);
  CHECK(table.find("Acc %") != std::string::npos);
  CHECK(table.find("confusion matrix") != std::string::npos);
}

TEST_CASE("evaluate_segmentor equals counts made from the model's own logits, scan by scan", "[stages][eval]") {
  const auto& model = probe_model();
  std::vector<limoe::stages::EvalProgress> seen;
  const auto r = limoe::stages::evaluate_segmentor(model, mixture_data(),
                                                   [&](const limoe::stages::EvalProgress& p) { seen.push_back(p); });
  REQUIRE(r.scans == 4);
  CHECK(seen.size() == 4);
  CHECK(seen.back().done == 4);
  limoe::stages::DataSourceConfig c;
  c.spec = mixture_data().spec;
  c.spec.cameras = {"none"};
  limoe::stages::DataSource src(c);
  const int64_t C = model.num_classes;
  std::vector<int64_t> counts(static_cast<size_t>(C * C), 0);
  for (int64_t i = 0; i < src.size(); ++i) {
    const auto batch = limoe::data::collate({src.get(i)});
    const at::Tensor pred = model.logits(limoe::backbones::BackboneInput::from_batch(batch)).argmax(1);
    for (int64_t k = 0; k < batch.num_points(); ++k) {
      const int64_t t = batch.labels[k].item<int64_t>();
      if (t < C) ++counts[static_cast<size_t>(t * C + pred[k].item<int64_t>())];
    }
  }
  CHECK(r.confusion.counts() == counts);
  // Splits: "val" needs sequence 08, which the synthetic set lacks; max_scans cuts.
  auto d = mixture_data();
  d.split = "val";
  CHECK_THROWS_WITH(limoe::stages::evaluate_segmentor(model, d), Catch::Contains("08") && Catch::Contains("present: 00"));
  d.split = "all";
  d.max_scans = 1;
  CHECK(limoe::stages::evaluate_segmentor(model, d).scans == 1);
}

TEST_CASE("eval errors: class count, truncated scan, label count mismatch, unlabeled scans", "[stages][eval]") {
  const auto& model = probe_model();
  auto d = mixture_data();
  d.spec.label_map = "semantickitti";  // 19 classes, the checkpoint predicts 15
  CHECK_THROWS_WITH(limoe::stages::evaluate_segmentor(model, d),
                    Catch::Contains(d.spec.root) && Catch::Contains("19 classes") && Catch::Contains(model.path));

  const fs::path root = copy_dataset("eval_bad_input");
  d = mixture_data();
  d.spec.root = root.string();
  const fs::path bin = root / "sequences/00/velodyne/000001.bin";
  fs::resize_file(bin, fs::file_size(bin) - 6);
  CHECK_THROWS_WITH(limoe::stages::evaluate_segmentor(model, d), Catch::Contains("000001.bin"));
  fs::remove_all(root);
  fs::copy(limoe::test::mixture_dataset(), root, fs::copy_options::recursive);
  const fs::path label = root / "sequences/00/labels/000002.label";
  fs::resize_file(label, fs::file_size(label) - 8);
  CHECK_THROWS_WITH(limoe::stages::evaluate_segmentor(model, d), Catch::Contains("000002.label"));
}

TEST_CASE("evaluate_robustness: every corrupted set, the clean set, CE and RR from the per-set mIoUs", "[stages][eval]") {
  const auto& model = probe_model();
  const fs::path out = limoe::test::scratch_dir("eval_robustness");
  limoe::corrupt::CorruptOptions o;
  o.input_root = limoe::test::mixture_dataset().string();
  o.sequences = {};
  o.label_map = "synthetic";
  o.output_root = out.string();
  o.corruptions = {"beam_missing", "crosstalk"};
  o.benchmark = limoe::corrupt::Benchmark::kNuScenesC;
  o.num_rings = 32;
  o.max_scans = 2;
  o.threads = 2;
  limoe::corrupt::write_corrupted_dataset(o);

  limoe::stages::EvalData clean;
  clean.max_scans = 2;
  const auto run = limoe::stages::evaluate_robustness(model, out.string(), clean, "");
  REQUIRE(run.sets.size() == 6);
  CHECK(run.clean.scans == 2);
  CHECK(run.clean.dataset == o.input_root);
  for (const auto& s : run.sets) CHECK(s.result.scans == 2);
  // The clean set is the manifest's input: equal to evaluating it directly.
  auto d = mixture_data();
  d.max_scans = 2;
  CHECK(run.clean.confusion.counts() == limoe::stages::evaluate_segmentor(model, d).confusion.counts());
  // CE / RR by hand with the nuScenes-C MinkUNet-18 averages (docs/formats.md §3.3): beam 68.54, cross 26.58.
  const double clean_miou = 100.0 * run.clean.confusion.miou();
  REQUIRE(run.report.corruptions.size() == 2);
  double mce = 0, mrr = 0;
  for (const auto& c : run.report.corruptions) {
    double sum = 0;
    for (const auto& s : run.sets)
      if (s.corruption == c.corruption) sum += 100.0 * s.result.confusion.miou();
    const double avg = sum / 3, base = c.corruption == "beam_missing" ? 68.54 : 26.58;
    CHECK(c.ce == Approx(100.0 * (100.0 - avg) / (100.0 - base)));
    CHECK(c.rr == Approx(100.0 * avg / clean_miou));
    mce += c.ce / 2;
    mrr += c.rr / 2;
  }
  CHECK(run.report.mce == Approx(mce));
  CHECK(run.report.mrr == Approx(mrr));
  CHECK_FALSE(run.report.complete);
  const nlohmann::json j = run.to_json();
  CHECK(j["sets"].size() == 6);
  CHECK(j["robustness"].contains("mCE"));
  // Any other baseline file.
  const fs::path base = out / "my_baseline.json";
  limoe::io::write_text_atomically(base.string(), R"({"name": "mine", "benchmark": "x", "unit": "percent", "clean": 50,
    "corruptions": {"beam_missing": {"average": 50}, "crosstalk": {"average": 50}}})");
  const auto mine = limoe::stages::evaluate_robustness(model, out.string(), clean, base.string());
  CHECK(mine.report.baseline == "mine");
  for (const auto& c : mine.report.corruptions) CHECK(c.ce == Approx(100.0 * (100.0 - c.average) / 50.0));
  CHECK_THROWS_WITH(limoe::stages::evaluate_robustness(model, (out / "nothing").string(), clean, ""),
                    Catch::Contains("corruptions.json"));

  // The released SemanticKITTI-C layout: <corruption>/<severity>/{velodyne,labels}, no manifest,
  // Robo3D's raw id 23 on corrupted points (here: every ignored point) reads as ignore.
  const fs::path released = limoe::test::scratch_dir("eval_robustness_released");
  for (const auto& set : run.sets) {
    const fs::path src = fs::path(set.root) / "sequences/00", dst = released / set.corruption / set.severity;
    fs::create_directories(dst / "labels");
    fs::copy(src / "velodyne", dst / "velodyne", fs::copy_options::recursive);
    for (const auto& e : fs::directory_iterator(src / "labels")) {
      std::string bytes = limoe::io::read_file(e.path().string());
      auto* v = reinterpret_cast<uint32_t*>(bytes.data());
      for (size_t i = 0; i < bytes.size() / 4; ++i)
        if (v[i] == 0) v[i] = 23;
      limoe::io::write_text_atomically((dst / "labels" / e.path().filename()).string(), bytes);
    }
  }
  limoe::stages::EvalData clean2 = mixture_data();
  clean2.max_scans = 2;
  CHECK_THROWS_WITH(limoe::stages::evaluate_robustness(model, released.string(), clean, ""), Catch::Contains("--data"));
  const auto rel = limoe::stages::evaluate_robustness(model, released.string(), clean2, "minkunet18-cr1.0_nuscenes-c");
  REQUIRE(rel.sets.size() == 6);
  for (size_t i = 0; i < rel.sets.size(); ++i) {
    CHECK(rel.sets[i].corruption == run.sets[i].corruption);
    CHECK(rel.sets[i].result.confusion.counts() == run.sets[i].result.confusion.counts());
  }
  CHECK(rel.report.mce == Approx(run.report.mce));
}

TEST_CASE("run_inference: .label = argmax through the inverse map, PLY and BEV files, error maps with labels", "[stages][eval]") {
  const auto& model = probe_model();
  const fs::path out = limoe::test::scratch_dir("eval_infer");
  limoe::stages::InferOptions o;
  o.input = (limoe::test::mixture_dataset() / "sequences/00/velodyne").string();
  o.output = out.string();
  o.ply = o.bev = true;
  o.bev_options.range = 30;
  o.bev_options.resolution = 0.2;
  o.max_scans = 2;
  const auto s = limoe::stages::run_inference(model, o);
  REQUIRE(s.scans.size() == 2);
  const auto inv = limoe::io::inverse_label_map(*model.label_map);
  for (const auto& r : s.scans) {
    CHECK(r.has_labels);  // found in ../labels
    const fs::path bin = fs::path(o.input) / (r.id + ".bin");
    const auto scan = limoe::data::read_kitti_scan(bin.string());
    const auto batch = limoe::data::collate({scan});
    const at::Tensor pred = model.logits(limoe::backbones::BackboneInput::from_batch(batch)).argmax(1);
    const at::Tensor raw = limoe::data::read_semantic_kitti_labels(r.label_file, scan.num_points());
    CHECK(at::equal(model.label_map->map(raw, r.label_file), pred));
    CHECK(fs::file_size(r.ply_file) > static_cast<uintmax_t>(15 * scan.num_points()));
    CHECK(fs::exists(r.bev_file));
    CHECK(fs::exists(r.error_file));
  }
  // A dataset root: the SemanticKITTI submission layout.
  o.input = limoe::test::mixture_dataset().string();
  o.ply = o.bev = false;
  o.max_scans = 1;
  const auto t = limoe::stages::run_inference(model, o);
  REQUIRE(t.scans.size() == 1);
  CHECK(t.scans[0].label_file == (out / "sequences/00/predictions/000000.label").string());
  CHECK(fs::exists(t.scans[0].label_file));
  // Bad input names the file.
  o.input = (out / "no_such.bin").string();
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains("no_such.bin"));
  const fs::path bad = out / "bad" / "x.bin";
  fs::create_directories(bad.parent_path());
  std::ofstream(bad, std::ios::binary) << "123456789";
  o.input = bad.parent_path().string();
  CHECK_THROWS_WITH(limoe::stages::run_inference(model, o), Catch::Contains("x.bin"));
}

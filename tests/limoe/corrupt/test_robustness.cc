// mCE / mRR: the paper's "Random" row and Robo3D's MinkUNet-18 self-consistency, hand-computed
// CE/RR, and baseline-file errors.
#include <cmath>

#include "limoe/metrics/robustness.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using limoe::metrics::compute_robustness;
using limoe::metrics::load_robustness_baseline;
using limoe::metrics::parse_robustness_baseline;

namespace {

double round2(double v) { return std::round(v * 100.0) / 100.0; }

}  // namespace

TEST_CASE("the paper's Random row reproduces against the nuScenes-C MinkUNet-18 baseline", "[corrupt][robustness]") {
  // LiMoE Table (Out-of-distribution robustness, nuScenes-C), "Full / Random": mCE 112.20, mRR 72.57.
  // Clean mIoU 74.66 is the Random full-label nuScenes result of the paper's main table.
  const std::string path =
      limoe::metrics::find_robustness_baseline(limoe::metrics::default_robustness_baseline("nuscenes-c"));
  CHECK(path == limoe::test::source_path("configs/robustness/baseline_minkunet18-cr1.0_nuscenes-c.json").string());
  const auto base = load_robustness_baseline(path);
  CHECK(base.clean == 75.76);
  const std::map<std::string, std::vector<double>> random = {
      {"fog", {62.96}},          {"wet_ground", {70.65}},   {"snow", {55.48}},
      {"motion_blur", {51.71}},  {"beam_missing", {62.01}}, {"crosstalk", {31.56}},
      {"incomplete_echo", {59.64}}, {"cross_sensor", {39.41}}};
  const auto r = compute_robustness(random, 74.66, base);
  CHECK(r.complete);
  CHECK(round2(r.mce) == 112.20);
  CHECK(round2(r.mrr) == 72.57);
  // One CE by hand: fog (100 - 62.96) / (100 - 53.64) = 79.896...%.
  CHECK(r.corruptions[0].corruption == "fog");
  CHECK(r.corruptions[0].ce == Approx(100.0 * 37.04 / 46.36));
  CHECK(r.corruptions[0].rr == Approx(100.0 * 62.96 / 74.66));
  // LiMoE (SuperFlow, full) row: mCE 88.42 recomputed (published 88.43), mRR 83.28 with clean 77.81.
  const std::map<std::string, std::vector<double>> limoe_row = {
      {"fog", {71.10}},          {"wet_ground", {75.92}},   {"snow", {65.66}},
      {"motion_blur", {63.86}},  {"beam_missing", {68.52}}, {"crosstalk", {60.78}},
      {"incomplete_echo", {61.91}}, {"cross_sensor", {50.66}}};
  const auto l = compute_robustness(limoe_row, 77.81, base);
  CHECK(round2(l.mce) == 88.42);
  CHECK(round2(l.mrr) == 83.28);
}

TEST_CASE("MinkUNet-18 against itself: mCE 100, published mRR", "[corrupt][robustness]") {
  const auto base = load_robustness_baseline(
      limoe::test::source_path("configs/robustness/baseline_minkunet18-cr1.0_semantickitti-c.json").string());
  REQUIRE(base.per_severity.size() == 8);
  const auto r = compute_robustness(base.per_severity, base.clean, base);
  CHECK(r.mce == Approx(100.0));
  for (const auto& c : r.corruptions) CHECK(c.ce == Approx(100.0));
  CHECK(round2(r.mrr) == 81.90);
  // Per-severity sums: a model at 50% everywhere on fog: CE = 3·50 / (38.29 + 41.68 + 52.41).
  std::map<std::string, std::vector<double>> one = {{"fog", {50, 50, 50}}};
  const auto f = compute_robustness(one, 60.0, base);
  CHECK_FALSE(f.complete);
  CHECK(f.corruptions[0].ce == Approx(100.0 * 150.0 / (38.29 + 41.68 + 52.41)));
  CHECK(f.corruptions[0].rr == Approx(100.0 * 50.0 / 60.0));
  CHECK(limoe::metrics::format_robustness_table(f).find("fog") != std::string::npos);
  CHECK(limoe::metrics::robustness_to_json(f).find("\"mCE\"") != std::string::npos);
  // WOD-C averages reproduce the published mRR too.
  const auto wod = load_robustness_baseline(
      limoe::test::source_path("configs/robustness/baseline_minkunet18-cr1.0_wod-c.json").string());
  std::map<std::string, std::vector<double>> w;
  for (const auto& [k, v] : wod.average) w[k] = {v};
  CHECK(round2(compute_robustness(w, wod.clean, wod).mrr) == 91.22);
}

TEST_CASE("robustness baseline files are checked", "[corrupt][robustness]") {
  CHECK_THROWS_WITH(parse_robustness_baseline("{\"clean\": 60, \"corruptions\": {\"fog\": {\"light\": 1}}}", "b.json"),
                    Catch::Contains("b.json") && Catch::Contains("corruptions.fog"));
  CHECK_THROWS_WITH(parse_robustness_baseline("{\"clean\": 60, \"colour\": 1, \"corruptions\": {}}", "b.json"),
                    Catch::Contains("colour"));
  CHECK_THROWS_WITH(parse_robustness_baseline("{\"corruptions\": {\"fog\": {\"average\": 1}}}", "b.json"),
                    Catch::Contains("clean"));
  const auto frac = parse_robustness_baseline(
      "{\"unit\": \"fraction\", \"clean\": 0.5, \"corruptions\": {\"fog\": {\"average\": 0.25}}}", "f.json");
  CHECK(frac.clean == Approx(50.0));
  CHECK(frac.average_of("fog") == Approx(25.0));
  CHECK_THROWS_WITH(frac.average_of("snow"), Catch::Contains("snow"));
  CHECK_THROWS_WITH(load_robustness_baseline("/nonexistent/base.json"), Catch::Contains("/nonexistent/base.json"));
  CHECK_THROWS_WITH(limoe::metrics::find_robustness_baseline("no-such-baseline"), Catch::Contains("no-such-baseline"));
  CHECK(limoe::metrics::find_robustness_baseline("x/y.json") == "x/y.json");
  CHECK_THROWS_WITH(limoe::metrics::default_robustness_baseline("kitti-c"), Catch::Contains("kitti-c"));
}

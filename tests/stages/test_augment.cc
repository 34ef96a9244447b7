// Augmentations against hand-computed transforms, draw frequencies, seeding, and the camera
// invariant (a transformed point projects where the original did).
#include <cmath>

#include "stages/common/augment.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using limoe::data::Scan;
using limoe::stages::AugmentConfig;
using limoe::stages::AugmentParams;

Scan small_scan() {
  Scan s;
  s.points = torch::tensor({{1.0f, 2.0f, 3.0f, 0.5f}, {-4.0f, 0.5f, -1.0f, 0.25f}, {0.0f, 0.0f, 0.0f, 1.0f}});
  s.source = "test";
  limoe::data::Camera cam;
  cam.name = "CAM";
  cam.lidar_to_cam = {0, -1, 0, 0.1, 0, 0, -1, 0.2, 1, 0, 0, -0.3, 0, 0, 0, 1};
  s.cameras.push_back(cam);
  return s;
}

}  // namespace

TEST_CASE("apply_augment matches the hand-computed flip, rotation and scale", "[stages][augment]") {
  const Scan s = small_scan();
  const auto original = s.points.clone();
  AugmentParams p;
  p.flip_x = true;
  p.angle_rad = M_PI / 2;  // (x, y) -> (-y, x)
  p.scale = 2.0;
  const Scan a = limoe::stages::apply_augment(s, p);
  // Point 0: flip x -> (-1, 2, 3); rotate 90° -> (-2, -1, 3); scale 2 -> (-4, -2, 6).
  CHECK(a.points[0][0].item<float>() == Approx(-4.0f).margin(1e-5));
  CHECK(a.points[0][1].item<float>() == Approx(-2.0f).margin(1e-5));
  CHECK(a.points[0][2].item<float>() == Approx(6.0f).margin(1e-5));
  CHECK(a.points[0][3].item<float>() == 0.5f);  // intensity untouched
  // Point 1: flip -> (4, 0.5, -1); rotate -> (-0.5, 4, -1); scale -> (-1, 8, -2).
  CHECK(a.points[1][0].item<float>() == Approx(-1.0f).margin(1e-5));
  CHECK(a.points[1][1].item<float>() == Approx(8.0f).margin(1e-5));
  CHECK(a.points[1][2].item<float>() == Approx(-2.0f).margin(1e-5));
  CHECK(s.points.equal(original));  // input untouched

  AugmentParams fy;
  fy.flip_y = true;
  const Scan b = limoe::stages::apply_augment(s, fy);
  CHECK(b.points.select(1, 1).equal(-s.points.select(1, 1)));
  CHECK(b.points.select(1, 0).equal(s.points.select(1, 0)));
  // Identity parameters give the same points.
  CHECK(limoe::stages::apply_augment(s, AugmentParams{}).points.equal(s.points));
}

TEST_CASE("Augmented points project through the updated camera as the originals did", "[stages][augment]") {
  const Scan s = small_scan();
  limoe::stages::Rng rng(11);
  for (int trial = 0; trial < 5; ++trial) {
    const Scan a = limoe::stages::augment_scan(s, AugmentConfig{}, rng);
    const auto& T0 = s.cameras[0].lidar_to_cam;
    const auto& T1 = a.cameras[0].lidar_to_cam;
    for (int64_t i = 0; i < s.points.size(0); ++i) {
      for (int r = 0; r < 3; ++r) {
        double c0 = T0[r * 4 + 3], c1 = T1[r * 4 + 3];
        for (int k = 0; k < 3; ++k) {
          c0 += T0[r * 4 + k] * s.points[i][k].item<float>();
          c1 += T1[r * 4 + k] * a.points[i][k].item<float>();
        }
        CHECK(c1 == Approx(c0).margin(1e-4));
      }
    }
  }
}

TEST_CASE("Augmentation draws: probabilities, ranges, seeding", "[stages][augment]") {
  AugmentConfig cfg;
  cfg.flip_x = 0.3;
  cfg.flip_y = 0.0;
  cfg.rotate_z_deg = {-10.0, 20.0};
  cfg.scale = {0.95, 1.05};
  limoe::stages::Rng rng(5);
  const int n = 4000;
  int fx = 0, fy = 0;
  double min_a = 1e9, max_a = -1e9, min_s = 1e9, max_s = -1e9;
  for (int i = 0; i < n; ++i) {
    const auto p = limoe::stages::sample_augment(cfg, rng);
    fx += p.flip_x;
    fy += p.flip_y;
    min_a = std::min(min_a, p.angle_rad), max_a = std::max(max_a, p.angle_rad);
    min_s = std::min(min_s, p.scale), max_s = std::max(max_s, p.scale);
  }
  // Binomial(4000, 0.3): sd = 29; 5 sd either side.
  CHECK(std::abs(fx - 0.3 * n) < 5 * 29);
  CHECK(fy == 0);
  CHECK(min_a >= -10.0 * M_PI / 180);
  CHECK(max_a <= 20.0 * M_PI / 180);
  CHECK(min_a < -9.0 * M_PI / 180);
  CHECK(max_a > 19.0 * M_PI / 180);
  CHECK(min_s >= 0.95);
  CHECK(max_s <= 1.05);
  CHECK(min_s < 0.951);
  CHECK(max_s > 1.049);
  AugmentConfig always;
  always.flip_x = always.flip_y = 1.0;
  const auto p1 = limoe::stages::sample_augment(always, rng);
  CHECK((p1.flip_x && p1.flip_y));

  // Same seed, same scan; another seed, another scan.
  const Scan s = small_scan();
  limoe::stages::Rng r1(42), r2(42), r3(43);
  const auto a1 = limoe::stages::augment_scan(s, AugmentConfig{}, r1);
  const auto a2 = limoe::stages::augment_scan(s, AugmentConfig{}, r2);
  const auto a3 = limoe::stages::augment_scan(s, AugmentConfig{}, r3);
  CHECK(a1.points.equal(a2.points));
  CHECK_FALSE(a1.points.equal(a3.points));
}

TEST_CASE("Augment config: defaults, none(), errors naming the key", "[stages][augment][errors]") {
  using limoe::config::ConfigObject;
  nlohmann::json empty = nlohmann::json::object();
  const auto d = AugmentConfig::read(ConfigObject(empty, "augment", "cfg.json"));
  CHECK(d.flip_x == 0.5);
  CHECK(d.scale[0] == 0.95);
  CHECK(d.scale[1] == 1.05);
  nlohmann::json j = {{"flip_x", 0.1}, {"rotate_z", {-5, 5}}, {"scale", {0.9, 1.1}}};
  const auto c = AugmentConfig::read(ConfigObject(j, "augment", "cfg.json"));
  CHECK(c.rotate_z_deg[1] == 5);
  nlohmann::json bad = {{"scale", {1.1, 0.9}}};
  CHECK_THROWS_WITH(AugmentConfig::read(ConfigObject(bad, "augment", "cfg.json")), Catch::Contains("augment.scale"));
  nlohmann::json typo = {{"flip", 0.5}};
  CHECK_THROWS_WITH(AugmentConfig::read(ConfigObject(typo, "augment", "cfg.json")),
                    Catch::Contains("augment.flip: unknown key"));
  limoe::stages::Rng rng(1);
  const Scan s = small_scan();
  CHECK(limoe::stages::augment_scan(s, AugmentConfig::none(), rng).points.equal(s.points));
}

// Statistical and exact checks of the geometric/sensor corruptions against slow references:
// beam missing, cross-sensor, crosstalk, motion blur, incomplete echo.
#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "limoe/corrupt/beam_missing.h"
#include "limoe/corrupt/cross_sensor.h"
#include "limoe/corrupt/crosstalk.h"
#include "limoe/corrupt/incomplete_echo.h"
#include "limoe/corrupt/motion_blur.h"
#include "tests/limoe/corrupt/corrupt_test_support.h"
#include "tests/support/tensor_values.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using namespace limoe::corrupt;  // NOLINT: test file
using limoe::test::kitti_context;
using limoe::test::real_kitti_scan;

namespace {

double stddev(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m += x;
  m /= v.size();
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / (v.size() - 1));
}

}  // namespace

TEST_CASE("beam missing removes exactly the drawn rings, drawn with replacement", "[corrupt][beam_missing]") {
  const auto ctx = kitti_context();
  const limoe::data::Scan scan = real_kitti_scan(1, /*keep_ring=*/false);  // rings recovered inside
  const std::vector<int64_t> rings = limoe::test::as_int64_vector(limoe::test::real_kitti_scan(1, true).ring);
  for (Severity sev : all_severities()) {
    const BeamMissingParams p = beam_missing_params(Benchmark::kSemanticKittiC, sev);
    const uint64_t seed = 11 + static_cast<uint64_t>(sev);
    const std::vector<int64_t> draws = beam_missing_draws(p, seed);
    REQUIRE(static_cast<int64_t>(draws.size()) == p.num_draws);
    const std::set<int64_t> dropped(draws.begin(), draws.end());
    for (int64_t b : dropped) CHECK((b >= 4 && b <= 58));
    const TrackedScan out = beam_missing(scan, sev, seed, ctx);
    // Slow reference: every point whose ring is not in the drawn set, in order.
    std::vector<int64_t> expect;
    for (size_t i = 0; i < rings.size(); ++i)
      if (!dropped.count(rings[i])) expect.push_back(static_cast<int64_t>(i));
    CHECK(limoe::test::as_int64_vector(out.source) == expect);
    const std::vector<int64_t> out_rings = limoe::test::as_int64_vector(out.scan.ring);
    std::set<int64_t> present(out_rings.begin(), out_rings.end());
    for (int64_t b : dropped) CHECK(present.count(b) == 0);
    CHECK(present.size() == 64 - dropped.size());
    CHECK(limoe::test::same_bits(out.scan.points, scan.points.index_select(0, out.source)));
    CHECK(limoe::test::same_bits(out.scan.labels, scan.labels.index_select(0, out.source)));
  }
  // With replacement: 48 draws from 55 ids give fewer than 48 distinct ids on average (E ≈ 32.8).
  double distinct = 0;
  const BeamMissingParams heavy = beam_missing_params(Benchmark::kSemanticKittiC, Severity::kHeavy);
  for (uint64_t s = 0; s < 200; ++s) {
    const auto d = beam_missing_draws(heavy, s);
    distinct += std::set<int64_t>(d.begin(), d.end()).size();
  }
  distinct /= 200;
  const double expected = 55.0 * (1.0 - std::pow(54.0 / 55.0, 48));
  CHECK(distinct == Approx(expected).epsilon(0.03));
  // nuScenes: 2..28.
  const BeamMissingParams nu = beam_missing_params(Benchmark::kNuScenesC, Severity::kModerate);
  CHECK((nu.num_draws == 16 && nu.first_beam == 2 && nu.last_beam == 28));
}

TEST_CASE("cross-sensor keeps the other beams and every 2nd remaining point", "[corrupt][cross_sensor]") {
  const auto ctx = kitti_context();
  const limoe::data::Scan scan = real_kitti_scan();
  const std::vector<int64_t> rings = limoe::test::as_int64_vector(scan.ring);
  CHECK(cross_sensor_beams(Benchmark::kSemanticKittiC, Severity::kLight).size() == 16);
  CHECK(cross_sensor_beams(Benchmark::kSemanticKittiC, Severity::kModerate).size() == 32);
  CHECK(cross_sensor_beams(Benchmark::kSemanticKittiC, Severity::kHeavy).size() == 48);
  CHECK(cross_sensor_beams(Benchmark::kNuScenesC, Severity::kLight).size() == 8);
  CHECK(cross_sensor_beams(Benchmark::kNuScenesC, Severity::kModerate).size() == 16);
  CHECK(cross_sensor_beams(Benchmark::kNuScenesC, Severity::kHeavy).size() == 24);
  for (Severity sev : all_severities()) {
    const auto& beams = cross_sensor_beams(Benchmark::kSemanticKittiC, sev);
    // Independent reference of the list: 1 + k·step for 16/32, and the 1.33-step truncation for 48
    // (computed in long double, whose products land on the same integers as numpy here).
    for (size_t k = 0; k < beams.size(); ++k) {
      if (sev == Severity::kLight) CHECK(beams[k] == 1 + 4 * static_cast<int64_t>(k));
      if (sev == Severity::kModerate) CHECK(beams[k] == 1 + 2 * static_cast<int64_t>(k));
      if (sev == Severity::kHeavy) CHECK(beams[k] == static_cast<int64_t>(1.0L + 1.33L * k));
    }
    const std::set<int64_t> removed(beams.begin(), beams.end());
    std::vector<int64_t> survivors, expect;
    for (size_t i = 0; i < rings.size(); ++i)
      if (!removed.count(rings[i])) survivors.push_back(static_cast<int64_t>(i));
    for (size_t k = 0; k < survivors.size(); k += 2) expect.push_back(survivors[k]);
    const TrackedScan out = cross_sensor(scan, sev, 0, ctx);
    CHECK(limoe::test::as_int64_vector(out.source) == expect);
    CHECK(out.scan.num_points() == static_cast<int64_t>((survivors.size() + 1) / 2));
    for (int64_t r : limoe::test::as_int64_vector(out.scan.ring)) CHECK_FALSE(removed.count(r));
    CHECK(limoe::test::same_bits(out.scan.points, scan.points.index_select(0, out.source)));
  }
}

TEST_CASE("crosstalk touches int(p·N) points, noise sigma 3, relabels them ignore", "[corrupt][crosstalk]") {
  const auto ctx = kitti_context();
  const limoe::data::Scan scan = real_kitti_scan();
  const int64_t n = scan.num_points();
  const int64_t ignore = ctx.label_map->ignore_index();
  const double fractions[3] = {0.006, 0.008, 0.010};
  for (Severity sev : all_severities()) {
    const double p = fractions[static_cast<int>(sev)];
    CHECK(crosstalk_params(Benchmark::kSemanticKittiC, sev).fraction == p);
    const TrackedScan out = crosstalk(scan, sev, 5, ctx);
    REQUIRE(out.scan.num_points() == n);
    const auto moved = limoe::test::as_int64_vector(out.moved);
    const int64_t count = std::count(moved.begin(), moved.end(), 1);
    CHECK(count == static_cast<int64_t>(p * n));  // 748, 997, 1246
    const at::Tensor diff = (out.scan.points - scan.points).contiguous();
    const float* d = diff.data_ptr<float>();
    const auto labels = limoe::test::as_int64_vector(out.scan.labels);
    const auto in_labels = limoe::test::as_int64_vector(scan.labels);
    std::vector<double> noise;
    int64_t untouched_changed = 0;
    for (int64_t i = 0; i < n; ++i) {
      if (moved[static_cast<size_t>(i)]) {
        CHECK(labels[static_cast<size_t>(i)] == ignore);
        for (int f = 0; f < 4; ++f) noise.push_back(d[i * 4 + f]);
      } else {
        untouched_changed += (d[i * 4] != 0 || d[i * 4 + 1] != 0 || d[i * 4 + 2] != 0 || d[i * 4 + 3] != 0);
        CHECK(labels[static_cast<size_t>(i)] == in_labels[static_cast<size_t>(i)]);
      }
    }
    CHECK(untouched_changed == 0);
    CHECK(stddev(noise) == Approx(3.0).epsilon(0.06));
  }
  CHECK(crosstalk_params(Benchmark::kNuScenesC, Severity::kLight).fraction == 0.03);
}

TEST_CASE("motion blur: global shift sigma and per-point jitter sigma as stated", "[corrupt][motion_blur]") {
  const auto ctx = kitti_context();
  const limoe::data::Scan scan = real_kitti_scan(4);
  const int64_t n = scan.num_points();
  const double sigmas[3] = {0.20, 0.25, 0.30};
  for (Severity sev : all_severities()) {
    const double s = sigmas[static_cast<int>(sev)];
    CHECK(motion_blur_params(Benchmark::kSemanticKittiC, sev).trans_std == s);
    const TrackedScan out = motion_blur(scan, sev, 3, ctx);
    CHECK(limoe::test::same_bits(out.scan.labels, scan.labels));
    const at::Tensor diff = (out.scan.points.to(at::kDouble) - scan.points.to(at::kDouble)).contiguous();
    const double* d = diff.data_ptr<double>();
    const double jitter[3] = {0.1 * s, 0.1 * s, 0.05 * s};
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<double> v(static_cast<size_t>(n));
      for (int64_t i = 0; i < n; ++i) v[static_cast<size_t>(i)] = d[i * 4 + axis];
      CHECK(stddev(v) == Approx(jitter[axis]).epsilon(0.03));
    }
    for (int64_t i = 0; i < n; ++i) CHECK(d[i * 4 + 3] == 0.0);
  }
  // The global translation: one draw per scan, so its sigma shows over many seeds (mean of the
  // per-point displacements removes the jitter).
  limoe::data::Scan tiny = scan;
  tiny.points = scan.points.slice(0, 0, 50).contiguous();
  tiny.labels = scan.labels.slice(0, 0, 50).contiguous();
  tiny.ring = scan.ring.slice(0, 0, 50).contiguous();
  std::vector<double> shift[3];
  for (uint64_t seed = 0; seed < 600; ++seed) {
    const TrackedScan out = motion_blur(tiny, Severity::kModerate, seed, ctx);
    const at::Tensor m = (out.scan.points.to(at::kDouble) - tiny.points.to(at::kDouble)).mean(0);
    for (int axis = 0; axis < 3; ++axis) shift[axis].push_back(m[axis].item<double>());
  }
  for (int axis = 0; axis < 3; ++axis) CHECK(stddev(shift[axis]) == Approx(0.25).epsilon(0.08));
}

TEST_CASE("incomplete echo removes int(ratio·count) of each vehicle class and nothing else", "[corrupt][incomplete_echo]") {
  const auto ctx = kitti_context();
  const limoe::data::Scan scan = real_kitti_scan();
  const auto before = limoe::test::label_counts(scan);
  const auto& lm = *ctx.label_map;
  const std::set<int64_t> vehicles = {lm.class_index("car"), lm.class_index("bicycle"), lm.class_index("motorcycle"),
                                      lm.class_index("truck"), lm.class_index("other-vehicle")};
  const double ratios[3] = {0.75, 0.85, 0.95};
  for (Severity sev : all_severities()) {
    const TrackedScan out = incomplete_echo(scan, sev, 9, ctx);
    const auto after = limoe::test::label_counts(out.scan);
    for (const auto& [label, count] : before) {
      const int64_t left = after.count(label) ? after.at(label) : 0;
      if (vehicles.count(label) && count > 10)
        CHECK(left == count - static_cast<int64_t>(ratios[static_cast<int>(sev)] * count));
      else
        CHECK(left == count);
    }
    CHECK(limoe::test::same_bits(out.scan.points, scan.points.index_select(0, out.source)));
    CHECK(limoe::test::same_bits(out.scan.labels, scan.labels.index_select(0, out.source)));
  }
  // Frame 0 has cars (train 0: 4234 points) and other-vehicle/truck counts from docs/fixtures.md.
  CHECK(before.at(lm.class_index("car")) == 4234);
  // A class with <= 10 points is left alone.
  const limoe::data::Scan small = limoe::test::ring_scan(64, /*cars=*/10);
  const TrackedScan out = incomplete_echo(small, Severity::kHeavy, 1, ctx);
  CHECK(out.scan.num_points() == small.num_points());
}

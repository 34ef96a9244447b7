// Fog (model tables and behaviour), wet ground and snow (flake planes, echo model) checks, plus the
// calibration reader and the ground/laser model helpers, against hand-computed references.
#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "limoe/corrupt/fog.h"
#include "limoe/corrupt/fog_tables.h"
#include "limoe/corrupt/laser_calibration.h"
#include "limoe/corrupt/laser_model.h"
#include "limoe/corrupt/snow.h"
#include "limoe/corrupt/snow_particles.h"
#include "limoe/corrupt/wet_ground.h"
#include "tests/limoe/corrupt/corrupt_test_support.h"
#include "tests/support/tensor_values.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using namespace limoe::corrupt;  // NOLINT: test file
using limoe::test::kitti_context;
using limoe::test::real_kitti_scan;

namespace {

double norm3(const float* p) { return std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]); }

// Robo3D's time-domain form of the soft-target integral, by a plain trapezoid over t, as an
// independent reference for fog_soft_integral (which integrates over range with Simpson).
double soft_integral_time_domain(double R, double alpha) {
  const double c = 299792458.0, tau = 20e-9;
  const int n = 200000;
  double sum = 0;
  for (int i = 0; i <= n; ++i) {
    const double t = 2 * tau * i / n;
    const double s = R - c * t / 2;
    double f = 0;
    if (s > 0.9) {
      const double xi = s >= 1.0 ? 1.0 : (s - 0.9) / 0.1;
      const double pulse = std::sin(M_PI * t / (2 * tau));
      f = pulse * pulse * std::exp(-2 * alpha * s) * xi / (s * s);
    }
    sum += (i == 0 || i == n) ? f / 2 : f;
  }
  return sum * 2 * tau / n;
}

}  // namespace

TEST_CASE("fog integral tables follow the model", "[corrupt][fog]") {
  for (double alpha : {0.0, 0.06}) {
    for (double R : {0.95, 2.0, 4.7, 12.0, 150.0})
      CHECK(fog_soft_integral(R, alpha) == Approx(soft_integral_time_domain(R, alpha)).epsilon(1e-4));
    const FogTable t = compute_fog_table(alpha);
    REQUIRE(t.distance.size() == 2001);
    CHECK(t.integral[0] == 0.0);
    // Running maximum: non-decreasing integral, fog distance never beyond the target.
    for (size_t k = 1; k < t.integral.size(); ++k) {
      CHECK(t.integral[k] >= t.integral[k - 1]);
      CHECK(t.distance[k] <= k * 0.1 + 1e-9);
    }
    // The strongest fog echo comes from about 4.6–4.7 m for any target beyond it.
    CHECK(t.distance.back() == Approx(alpha == 0.0 ? 4.70 : 4.60).margin(0.11));
    CHECK(t.index(13.04) == 130);
    CHECK(t.index(250.0) == 2000);
  }
  // Stronger attenuation -> weaker fog return; the cache returns one table per α.
  CHECK(fog_table(0.06)->integral.back() < fog_table(0.0)->integral.back());
  CHECK(fog_table(0.02).get() == fog_table(0.02).get());
}

TEST_CASE("fog attenuates far points more than near ones and more with larger beta", "[corrupt][fog]") {
  const auto ctx = kitti_context();
  const limoe::data::Scan scan = real_kitti_scan(2);
  const int64_t n = scan.num_points();
  const int64_t ignore = ctx.label_map->ignore_index();
  const float* in = scan.points.data_ptr<float>();
  int64_t prev_fog = -1;
  for (Severity sev : all_severities()) {
    FogParams p = fog_params(Benchmark::kSemanticKittiC, sev);
    p.alphas = {0.03};
    double alpha = -1;
    const TrackedScan out = fog_with(scan, p, 7, ctx, &alpha);
    CHECK(alpha == 0.03);
    REQUIRE(out.scan.num_points() == n);
    const float* o = out.scan.points.data_ptr<float>();
    const auto moved = limoe::test::as_int64_vector(out.moved);
    const auto labels = limoe::test::as_int64_vector(out.scan.labels);
    // Fog share per range band must grow with range.
    const double bands[4] = {0, 10, 25, 200};
    int64_t fog_in[3] = {0, 0, 0}, all_in[3] = {0, 0, 0};
    int64_t fog = 0;
    for (int64_t i = 0; i < n; ++i) {
      const double r = norm3(in + i * 4);
      const int b = r < bands[1] ? 0 : r < bands[2] ? 1 : 2;
      ++all_in[b];
      if (moved[static_cast<size_t>(i)]) {
        ++fog_in[b];
        ++fog;
        CHECK(labels[static_cast<size_t>(i)] == ignore);
        // Along the same line through the sensor (either side, Robo3D's noise factor may flip it).
        const double cosang = (double(in[i * 4]) * o[i * 4] + double(in[i * 4 + 1]) * o[i * 4 + 1] +
                               double(in[i * 4 + 2]) * o[i * 4 + 2]) / (norm3(in + i * 4) * norm3(o + i * 4));
        CHECK(std::fabs(cosang) == Approx(1.0).margin(1e-4));
      } else {
        // Hard step: exactly exp(-2αr)·I.
        CHECK(o[i * 4 + 3] == Approx(std::exp(-2 * 0.03 * r) * in[i * 4 + 3]).margin(1e-6));
        CHECK(o[i * 4] == in[i * 4]);
      }
    }
    const double share[3] = {double(fog_in[0]) / all_in[0], double(fog_in[1]) / all_in[1], double(fog_in[2]) / all_in[2]};
    CHECK(share[0] <= share[1]);
    CHECK(share[1] < share[2]);
    CHECK(fog > prev_fog);  // larger beta -> more fog points
    prev_fog = fog;
  }
  // The SemanticKITTI-C parameters do not round the hard step; nuScenes-C does.
  CHECK_FALSE(fog_params(Benchmark::kSemanticKittiC, Severity::kLight).round_hard_step);
  CHECK(fog_params(Benchmark::kNuScenesC, Severity::kLight).round_hard_step);
  CHECK(fog_params(Benchmark::kSemanticKittiC, Severity::kHeavy).beta == 0.2);
}

TEST_CASE("wet ground removes only ground points and darkens the rest of the ground", "[corrupt][wet_ground]") {
  const auto ctx = kitti_context();
  const limoe::data::Scan scan = real_kitti_scan(2);
  const auto& lm = *ctx.label_map;
  const std::set<int64_t> ground = {lm.class_index("road"), lm.class_index("parking"), lm.class_index("sidewalk"),
                                    lm.class_index("other-ground")};
  const auto in_labels = limoe::test::as_int64_vector(scan.labels);
  std::vector<int64_t> non_ground;
  for (size_t i = 0; i < in_labels.size(); ++i)
    if (!ground.count(in_labels[i])) non_ground.push_back(static_cast<int64_t>(i));
  int64_t prev_kept = -1;
  double prev_ratio = 2.0;
  double ground_in = 0;  // total ground intensity before: removed points count as dark
  for (size_t i = 0; i < in_labels.size(); ++i)
    if (ground.count(in_labels[i])) ground_in += scan.points.data_ptr<float>()[i * 4 + 3];
  for (Severity sev : all_severities()) {
    const TrackedScan out = wet_ground(scan, sev, 0, ctx);
    const auto src = limoe::test::as_int64_vector(out.source);
    // Non-ground points come first, all of them, unchanged and in order.
    REQUIRE(src.size() >= non_ground.size());
    CHECK(std::vector<int64_t>(src.begin(), src.begin() + static_cast<std::ptrdiff_t>(non_ground.size())) == non_ground);
    const int64_t ng = static_cast<int64_t>(non_ground.size());
    CHECK(limoe::test::same_bits(out.scan.points.slice(0, 0, ng), scan.points.index_select(0, at::tensor(non_ground))));
    // The rest are ground points, never brighter than before, darker on average.
    double sum_out = 0;
    for (size_t k = non_ground.size(); k < src.size(); ++k) {
      CHECK(ground.count(in_labels[static_cast<size_t>(src[k])]));
      const float before = scan.points.data_ptr<float>()[src[k] * 4 + 3];
      const float after = out.scan.points.data_ptr<float>()[k * 4 + 3];
      CHECK(after <= before);
      sum_out += after;
    }
    const int64_t kept = static_cast<int64_t>(src.size() - non_ground.size());
    const int64_t total_ground = static_cast<int64_t>(in_labels.size() - non_ground.size());
    CHECK(kept < total_ground);
    const double ratio = sum_out / ground_in;
    CHECK(ratio < 1.0);
    CHECK(ratio <= prev_ratio);  // more water -> darker
    if (prev_kept >= 0) CHECK(kept <= prev_kept);
    prev_kept = kept;
    prev_ratio = ratio;
    CHECK(limoe::test::same_bits(out.scan.labels, scan.labels.index_select(0, out.source)));
  }
  // Fewer than 1000 ground points: unchanged.
  const limoe::data::Scan small = limoe::test::ring_scan(8);
  const TrackedScan same = wet_ground(small, Severity::kHeavy, 0, ctx);
  CHECK(limoe::test::same_bits(same.scan.points, small.points));
}

TEST_CASE("water film transmittance and the laser fits match hand values", "[corrupt][laser_model]") {
  // Normal incidence: R = ((n1-n2)/(n1+n2))², T = 1-R each way; ts = T·ρ·T / (1 - ρ·R).
  const double n1 = 1.0003, n2 = 1.33, R = std::pow((n1 - n2) / (n1 + n2), 2), T = 1 - R;
  CHECK(water_transmittance(0.0, 0.5) == Approx(T * 0.5 * T / (1 - 0.5 * R)).epsilon(1e-9));
  CHECK(water_transmittance(1.4, 0.5) < water_transmittance(0.3, 0.5));
  const auto line = fit_line({0, 1, 2, 3}, {1, 3, 5, 7});
  CHECK(line[0] == Approx(2.0));
  CHECK(line[1] == Approx(1.0));
  const auto quad = fit_quadratic({10, 20, 30, 40, 50}, {0.5 * 100 - 3 * 10 + 7, 0.5 * 400 - 60 + 7, 0.5 * 900 - 90 + 7,
                                                        0.5 * 1600 - 120 + 7, 0.5 * 2500 - 150 + 7});
  CHECK(quad[0] == Approx(0.5).epsilon(1e-9));
  CHECK(quad[1] == Approx(-3.0).epsilon(1e-9));
  CHECK(quad[2] == Approx(7.0).epsilon(1e-7));
  CHECK(flat_earth_incidence(3, 4, -5) == Approx(std::acos(5.0 / std::sqrt(50.0))));
}

TEST_CASE("laser calibration YAML reader", "[corrupt][snow]") {
  const auto cal = limoe::test::hdl64_calibration();
  REQUIRE(cal->lasers.size() == 64);
  for (size_t i = 0; i < 64; ++i) CHECK(cal->lasers[i].laser_id == static_cast<int64_t>(i));
  CHECK(cal->lasers[0].focal_distance == 8.0);
  CHECK(cal->lasers[0].focal_slope == Approx(0.94999999));
  CHECK(cal->lasers[0].vert_correction == Approx(-0.12658417533780103));
  CHECK(cal->lasers[63].min_intensity == 0.0);  // the entry has no min_intensity
  CHECK(cal->lasers[0].min_intensity == 40.0);
  CHECK(cal->lasers[cal->nearest_by_elevation(0.0036)].laser_id == 2);
  CHECK_THROWS_WITH(parse_laser_calibration("lasers:\n- {laser_id: 0}\nnum_lasers: 1\n", "x.yaml"),
                    Catch::Contains("x.yaml") && Catch::Contains("vert_correction"));
  CHECK_THROWS_WITH(parse_laser_calibration(
                        "lasers:\n- {laser_id: 0, vert_correction: 0, rot_correction: 0, focal_distance: 1, "
                        "focal_slope: 1}\nnum_lasers: 2\n",
                        "y.yaml"),
                    Catch::Contains("num_lasers"));
  CHECK_THROWS_WITH(read_laser_calibration("/nonexistent/calib.yaml"), Catch::Contains("/nonexistent/calib.yaml"));
}

TEST_CASE("snowflake planes: occupancy, Gunn-Marshall sizes, no overlaps", "[corrupt][snow]") {
  // Robo3D's file names pin these conversions: gunn_2.2383844962893775_6.944444444444445e-07 (light).
  CHECK(snowfall_to_rainfall_rate(0.5, 2.0) == Approx(2.2383844962893775).epsilon(1e-12));
  CHECK(snow_occupancy(0.5, 2.0) == Approx(6.944444444444445e-07).epsilon(1e-12));
  CHECK(snowfall_to_rainfall_rate(2.5, 1.6) == Approx(34.97475775452152).epsilon(1e-12));
  CHECK(snow_occupancy(1.0, 1.6) == Approx(1.7361111111111108e-06).epsilon(1e-12));
  // A dense small plane so overlaps would be likely if the test were wrong.
  const double occ = 2e-3, rain = 8.847991609353935, radius = 1.2;
  const ParticlePattern pat = sample_particle_pattern(occ, rain, radius, 123);
  const double target = occ * M_PI * radius * radius;
  CHECK(pat.occupied_area >= target);
  CHECK(pat.occupied_area < target + M_PI * 0.01 * 0.01);
  const size_t n = pat.size();
  REQUIRE(n > 500);
  const std::vector<Flake> flakes = pat.flakes();
  REQUIRE(flakes.size() == n);
  std::vector<double> x(n), y(n), r(n);
  double mean_r = 0;
  for (size_t i = 0; i < n; ++i) {
    x[i] = flakes[i].range * std::cos(flakes[i].azimuth);
    y[i] = flakes[i].range * std::sin(flakes[i].azimuth);
    r[i] = flakes[i].range * std::sin(flakes[i].half_width);
    mean_r += r[i];
    CHECK(flakes[i].range <= radius);
    CHECK(flakes[i].range > r[i]);
  }
  mean_r /= n;
  int64_t overlaps = 0;
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      overlaps += std::hypot(x[i] - x[j], y[i] - y[j]) <= (r[i] + r[j]) * (1 - 1e-6);
  CHECK(overlaps == 0);
  // Disk radius = (D/2)·sqrt(1-u²), u ~ U(-1, 1): E[r] = π/8 · E[D], E[D] = 1/Λ (cm).
  const double mean_d = 0.01 / gunn_marshall_rate(rain);
  CHECK(mean_r == Approx(M_PI / 8 * mean_d).epsilon(0.08));
  // Every particle is found exactly once through the azimuth index, also across the 0/2π seam.
  for (size_t i = 0; i < n; i += 37) {
    for (double shift : {0.0, 2 * M_PI}) {
      int found = 0;
      const double a = flakes[i].azimuth + (flakes[i].azimuth < 1e-3 ? shift : 0.0);
      pat.for_each_candidate(a - 2e-3, a + 2e-3, [&](const Flake& f) { found += f.index() == i; });
      CHECK(found == 1);
    }
  }
}

TEST_CASE("snow moves points onto flakes as ignore, more at heavier snowfall", "[corrupt][snow]") {
  const auto ctx = kitti_context(/*with_calibration=*/true);
  const limoe::data::Scan scan = real_kitti_scan(2);
  const int64_t ignore = ctx.label_map->ignore_index();
  const float* in = scan.points.data_ptr<float>();
  int64_t prev_moved = -1;
  for (Severity sev : all_severities()) {
    const TrackedScan out = snow(scan, sev, 21, ctx);
    const auto src = limoe::test::as_int64_vector(out.source);
    const auto moved = limoe::test::as_int64_vector(out.moved);
    const auto labels = limoe::test::as_int64_vector(out.scan.labels);
    const auto in_labels = limoe::test::as_int64_vector(scan.labels);
    const float* o = out.scan.points.data_ptr<float>();
    int64_t n_moved = 0;
    for (size_t k = 0; k < src.size(); ++k) {
      const float* a = in + src[k] * 4;
      const float* b = o + k * 4;
      if (moved[k]) {
        ++n_moved;
        CHECK(labels[k] == ignore);
        // A flake echo is nearer than the hit object, on the same ray.
        CHECK(norm3(b) < norm3(a));
        const double cosang = (double(a[0]) * b[0] + double(a[1]) * b[1] + double(a[2]) * b[2]) / (norm3(a) * norm3(b));
        CHECK(cosang == Approx(1.0).margin(1e-5));
      } else {
        CHECK(labels[k] == in_labels[static_cast<size_t>(src[k])]);
        CHECK(b[0] == a[0]);  // attenuated or unchanged echoes stay where they were
      }
      CHECK((b[3] >= 0.0f && b[3] <= 1.0f));
    }
    CHECK(std::is_sorted(src.begin(), src.end()));
    CHECK(n_moved > prev_moved);
    prev_moved = n_moved;
    CHECK(out.scan.num_points() < scan.num_points());  // the noise floor drops some returns
  }
  CHECK(prev_moved > 0);
  // Without the calibration file the model still runs (no focal correction).
  const TrackedScan plain = snow(scan, Severity::kLight, 21, kitti_context(false));
  CHECK(plain.scan.num_points() > 0);
}

// The synthetic world in memory: primitives and grid traversal against brute force, determinism
// (seeds, threads), class coverage, sensor geometry, and LiDAR <-> camera mask consistency.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <cmath>
#include <set>

#include "limoe/data/synthetic/classes.h"
#include "limoe/data/synthetic/geometry.h"
#include "limoe/data/synthetic/lidar.h"
#include "limoe/data/synthetic/rng.h"
#include "limoe/data/synthetic/scene.h"
#include "limoe/data/synthetic/tracer.h"
#include "limoe/data/synthetic/world.h"
#include "tests/limoe/data/test_synthetic_support.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace syn = limoe::data::synthetic;
using limoe::data::Scan;
using limoe::data::SyntheticOptions;
using limoe::data::SyntheticWorld;

bool same_scan(const Scan& a, const Scan& b) {
  if (!at::equal(a.points, b.points) || !at::equal(a.labels, b.labels) || !at::equal(a.ring, b.ring)) return false;
  if (a.cameras.size() != b.cameras.size()) return false;
  for (size_t c = 0; c < a.cameras.size(); ++c)
    if (!at::equal(a.cameras[c].image, b.cameras[c].image) || !at::equal(a.cameras[c].class_mask, b.cameras[c].class_mask))
      return false;
  return true;
}

syn::Primitive make(syn::Shape shape, syn::Vec3 c, syn::Vec3 size, double yaw = 0) {
  syn::Primitive p;
  p.shape = shape;
  p.center = c;
  p.size = size;
  p.yaw = yaw;
  p.finalize();
  return p;
}

}  // namespace

TEST_CASE("synthetic primitives: hand-computed hits", "[data][synthetic][geometry]") {
  syn::RayHit h;
  // Unit box at x = 5: the ray along +x enters at x = 4.5 through the -x face.
  const auto box = make(syn::Shape::kBox, {5, 0, 0}, {0.5, 0.5, 0.5});
  REQUIRE(syn::intersect(box, {0, 0, 0}, {1, 0, 0}, 1e-6, 100, h));
  CHECK(h.t == Approx(4.5));
  CHECK(h.normal.x == Approx(-1.0));
  CHECK_FALSE(syn::intersect(box, {0, 2, 0}, {1, 0, 0}, 1e-6, 100, h));
  CHECK_FALSE(syn::intersect(box, {0, 0, 0}, {1, 0, 0}, 1e-6, 4.0, h));  // beyond t_max
  // Rotated by 45 deg, its corner points at the origin: hit at 5 - sqrt(0.5).
  const auto diamond = make(syn::Shape::kBox, {5, 0, 0}, {0.5, 0.5, 0.5}, 0.785398163397448);
  REQUIRE(syn::intersect(diamond, {0, 0, 0}, {1, 0, 0}, 1e-6, 100, h));
  CHECK(h.t == Approx(5 - std::sqrt(0.5)));
  // Vertical cylinder radius 1 at (10, 0), z in [0, 2]: side hit at x = 9; from above the top cap.
  const auto cyl = make(syn::Shape::kFrustum, {10, 0, 0}, {1, 1, 2});
  REQUIRE(syn::intersect(cyl, {0, 0, 1}, {1, 0, 0}, 1e-6, 100, h));
  CHECK(h.t == Approx(9.0));
  CHECK(h.normal.x == Approx(-1.0));
  REQUIRE(syn::intersect(cyl, {10, 0, 5}, {0, 0, -1}, 1e-6, 100, h));
  CHECK(h.t == Approx(3.0));
  CHECK(h.normal.z == Approx(1.0));
  CHECK_FALSE(syn::intersect(cyl, {0, 0, 2.5}, {1, 0, 0}, 1e-6, 100, h));
  // Cone r0 = 1 at z = 0 to r1 = 0 at z = 2: at height 1 the radius is 0.5.
  const auto cone = make(syn::Shape::kFrustum, {10, 0, 0}, {1, 0, 2});
  REQUIRE(syn::intersect(cone, {0, 0, 1}, {1, 0, 0}, 1e-6, 100, h));
  CHECK(h.t == Approx(9.5));
  // Ellipsoid radii (2, 1, 1) at x = 10: hit at x = 8; sphere seen from the side at y = 0.6.
  const auto ell = make(syn::Shape::kEllipsoid, {10, 0, 0}, {2, 1, 1});
  REQUIRE(syn::intersect(ell, {0, 0, 0}, {1, 0, 0}, 1e-6, 100, h));
  CHECK(h.t == Approx(8.0));
  const auto sph = make(syn::Shape::kEllipsoid, {10, 0, 0}, {1, 1, 1});
  REQUIRE(syn::intersect(sph, {0, 0.6, 0}, {1, 0, 0}, 1e-6, 100, h));
  CHECK(h.t == Approx(10 - 0.8));
  // Quaternion round trip of a rotation.
  const syn::Mat3 r = syn::Mat3::rot_z(0.3) * syn::Mat3::rot_y(-0.2) * syn::Mat3::rot_x(0.1);
  const syn::Mat3 back = syn::Mat3::from_quaternion(r.to_quaternion());
  for (int i = 0; i < 9; ++i) CHECK(back.m[i] == Approx(r.m[i]).margin(1e-12));
}

TEST_CASE("synthetic tracer: grid traversal finds the same hit as testing every primitive", "[data][synthetic][tracer]") {
  syn::SceneSpec spec;
  spec.seed = 12345;
  const syn::Scene scene = syn::build_scene(spec);
  REQUIRE(scene.objects.size() > 100);
  const syn::SceneSnapshot snap(scene, 1.5);
  syn::TraceScratch scratch = snap.make_scratch();
  syn::Rng rng(7);
  const syn::Rigid ego = scene.ego.pose(1.5);
  int hits = 0, mismatches = 0;
  for (int k = 0; k < 3000; ++k) {
    const syn::Vec3 o = ego.apply({rng.uniform(-1, 2), rng.uniform(-1, 1), rng.uniform(0.3, 2.5)});
    const double az = rng.uniform(0, 6.283185307179586), el = rng.uniform(-0.6, 0.5);
    const syn::Vec3 d{std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
    // Reference: every primitive, then the ground plane.
    double best = 150;
    int best_obj = -2;
    syn::RayHit rh;
    for (size_t i = 0; i < scene.objects.size(); ++i)
      if (syn::intersect(snap.primitive(static_cast<int>(i)), o, d, 1e-6, best, rh)) {
        best = rh.t;
        best_obj = static_cast<int>(i);
      }
    if (d.z < 0 && -o.z / d.z < best) {
      best = -o.z / d.z;
      best_obj = -1;
    }
    syn::SurfaceHit hit;
    const bool got = snap.trace(o, d, 150, scratch, hit);
    if (best_obj == -2) {
      if (got) ++mismatches;
      continue;
    }
    ++hits;
    if (!got || hit.object != best_obj || std::abs(hit.t - best) > 1e-9) ++mismatches;
  }
  CHECK(hits > 2000);
  CHECK(mismatches == 0);
}

TEST_CASE("synthetic world: presets, option checks and determinism", "[data][synthetic][determinism]") {
  const auto nu = SyntheticOptions::from_preset("nuscenes-like");
  CHECK(nu.beams == 32);
  CHECK(nu.fov_up_deg == 10.0);
  CHECK(nu.fov_down_deg == -30.0);
  CHECK(nu.azimuth_steps == 1084);
  const auto ki = SyntheticOptions::from_preset("kitti-like");
  CHECK(ki.beams == 64);
  CHECK(ki.fov_up_deg == 3.0);
  CHECK(ki.fov_down_deg == -25.0);
  CHECK(ki.azimuth_steps == 2048);
  CHECK_THROWS_WITH(SyntheticOptions::from_preset("waymo-like"), Catch::Contains("waymo-like"));
  SyntheticOptions bad = nu;
  bad.num_cameras = 7;
  CHECK_THROWS_WITH(SyntheticWorld(bad), Catch::Contains("num_cameras"));
  bad = nu;
  bad.fov_up_deg = -40;
  CHECK_THROWS_WITH(SyntheticWorld(bad), Catch::Contains("fov"));

  SyntheticOptions o = nu;
  o.seed = 3;
  o.num_cameras = 2;
  const SyntheticWorld world(o);
  const Scan a = world.generate(4);
  const Scan b = world.generate(4);
  REQUIRE(a.num_points() > 10000);
  CHECK(same_scan(a, b));

  SyntheticOptions other = o;
  other.seed = 4;
  const Scan c = SyntheticWorld(other).generate(4);
  CHECK_FALSE(same_scan(a, c));
  CHECK_FALSE(same_scan(a, world.generate(5)));  // next scan of the same scene: the ego moved

  const int threads = at::get_num_threads();
  at::set_num_threads(1);
  const Scan one = world.generate(4);
  at::set_num_threads(2);
  const Scan two = world.generate(4);
  at::set_num_threads(threads);
  CHECK(same_scan(one, two));
  CHECK(same_scan(one, a));
}

TEST_CASE("synthetic world: at least 12 classes over a few scans, and varied layouts", "[data][synthetic][coverage]") {
  SyntheticOptions o = SyntheticOptions::from_preset("nuscenes-like");
  o.num_cameras = 0;
  o.scans_per_scene = 1;  // every scan a new street
  o.seed = 1;
  const SyntheticWorld world(o);
  const int64_t C = world.label_map().num_classes();
  REQUIRE(C == 15);
  std::set<int64_t> seen;
  std::vector<int64_t> per_scan;
  for (int64_t i = 0; i < 4; ++i) {
    const Scan s = world.generate(i);
    limoe::data::validate_scan(s, C);
    const at::Tensor u = std::get<0>(at::_unique(s.labels));
    per_scan.push_back(u.numel());
    for (int64_t k = 0; k < u.numel(); ++k) seen.insert(u[k].item<int64_t>());
  }
  CHECK(seen.count(world.label_map().ignore_index()) == 0);  // every return hit a labelled surface
  CHECK(seen.size() >= 12);
  for (int64_t n : per_scan) CHECK(n >= 8);
  // Different streets: the road's share of the points differs between scans.
  std::set<int64_t> road_counts;
  for (int64_t i = 0; i < 4; ++i) road_counts.insert((world.generate(i).labels == 0).sum().item<int64_t>());
  CHECK(road_counts.size() == 4);
}

TEST_CASE("synthetic LiDAR geometry: rings, elevations, order, range, frames", "[data][synthetic][geometry]") {
  for (const char* preset : {"kitti-like", "nuscenes-like"}) {
    SECTION(preset) {
      SyntheticOptions o = SyntheticOptions::from_preset(preset);
      o.num_cameras = 0;
      o.seed = 11;
      const SyntheticWorld world(o);
      const limoe::data::SyntheticFrame f = world.generate_frame(2);
      const int64_t n = f.num_points();
      REQUIRE(n > 10000);
      const bool kitti = o.convention == "kitti";
      std::vector<std::vector<double>> elev(static_cast<size_t>(o.beams));
      double max_norm = 0, max_int = 0;
      int64_t order_breaks = 0, columns = 1;
      for (int64_t i = 0; i < n; ++i) {
        const float* p = &f.points[static_cast<size_t>(i) * 4];
        const int32_t r = f.ring[static_cast<size_t>(i)];
        REQUIRE(r >= 0);
        REQUIRE(r < o.beams);
        const double d = std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]);
        max_norm = std::max(max_norm, d);
        max_int = std::max(max_int, double(p[3]));
        CHECK(p[3] >= 0);
        elev[static_cast<size_t>(r)].push_back(std::asin(p[2] / d) * 180 / 3.14159265358979323846);
        if (i > 0) {
          const int32_t prev = f.ring[static_cast<size_t>(i - 1)];
          if (kitti && r < prev) ++order_breaks;    // ring-major: rings never go back
          if (!kitti && r <= prev) ++columns;       // column-major: rings rise inside a column
        }
      }
      CHECK(max_norm <= o.max_range + 1e-3);
      CHECK(max_int <= (kitti ? 1.0 : 255.0));
      CHECK(max_int > (kitti ? 0.3 : 60.0));
      CHECK(order_breaks == 0);
      if (!kitti) {
        CHECK(columns <= o.azimuth_steps);
        CHECK(columns > o.azimuth_steps * 0.9);
      }
      // Every point of a ring lies on that beam's cone (the noise is along the ray); the top beam
      // is ring 0 for KITTI-like files and ring B-1 for nuScenes-like ones.
      double prev_median = kitti ? 1e9 : -1e9;
      for (int r = 0; r < o.beams; ++r) {
        auto& e = elev[static_cast<size_t>(r)];
        REQUIRE(e.size() > 20);
        std::sort(e.begin(), e.end());
        const double med = e[e.size() / 2];
        CHECK(e.back() - e.front() < 0.01);
        if (kitti) CHECK(med < prev_median);
        else CHECK(med > prev_median);
        prev_median = med;
      }
      const double top = kitti ? elev.front()[0] : elev.back()[0];
      const double bottom = kitti ? elev.back()[0] : elev.front()[0];
      CHECK(top == Approx(o.fov_up_deg).margin(0.01));
      CHECK(bottom == Approx(o.fov_down_deg).margin(0.01));
      // The LiDAR frame's forward axis: ego +x is lidar +x (KITTI) or lidar +y (nuScenes).
      const auto& m = f.lidar_to_ego;
      if (kitti) CHECK(m[0] > 0.99);
      else CHECK(m[1] > 0.99);
      // Lane markings and moving cars are separate raw ids on disk, merged by the label map.
      std::set<int> raw(f.raw_labels.begin(), f.raw_labels.end());
      CHECK(raw.count(syn::kUnlabeled) == 0);
      CHECK(raw.count(syn::kRoad) == 1);
    }
  }
}

TEST_CASE("synthetic world: LiDAR points land on mask pixels of their class", "[data][synthetic][consistency]") {
  for (const char* preset : {"kitti-like", "nuscenes-like"}) {
    SECTION(preset) {
      SyntheticOptions o = SyntheticOptions::from_preset(preset);
      o.num_cameras = std::string(preset) == "kitti-like" ? 1 : 6;
      o.seed = 5;
      const SyntheticWorld world(o);
      for (int64_t index : {0, 7}) {
        const Scan s = world.generate(index);
        REQUIRE(s.cameras.size() == static_cast<size_t>(o.num_cameras));
        int64_t total = 0, agree = 0;
        for (const auto& cam : s.cameras) {
          REQUIRE(cam.image.sizes() == at::IntArrayRef({o.image_height, o.image_width, 3}));
          const auto a = limoe::test::mask_agreement(s.points, s.labels, cam, cam.lidar_to_cam);
          INFO(preset << " scan " << index << " " << cam.name << ": " << a.agree << " / " << a.projected);
          CHECK(a.projected > 300);
          // A side camera passing a parked car a metre away sees the car hide a little more than the
          // LiDAR 0.25 m beside it does (parallax); the front camera and the whole rig stay >= 95 %.
          CHECK(a.rate() >= (cam.name == "CAM_FRONT" || cam.name == "image_2" ? 0.95 : 0.90));
          total += a.projected;
          agree += a.agree;
        }
        INFO(preset << " scan " << index << " all cameras: " << agree << " / " << total);
        CHECK(static_cast<double>(agree) / static_cast<double>(total) >= 0.95);
        // The ring of cameras sees most of the scan.
        if (o.num_cameras == 6) CHECK(total > s.num_points() / 2);
      }
    }
  }
}

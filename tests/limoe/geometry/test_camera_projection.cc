// Camera projection against points placed by hand on known pixels.
#include <ATen/ATen.h>

#include "limoe/geometry/camera_projection.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
limoe::data::Camera front_camera() {
  limoe::data::Camera c;
  c.name = "test";
  c.width = 200;
  c.height = 100;
  c.intrinsics = {100, 0, 100, 0, 100, 50, 0, 0, 1};
  // lidar (x fwd, y left, z up) -> camera (x right, y down, z fwd), then 0.5 m down the camera z axis
  c.lidar_to_cam = {0, -1, 0, 0,   0, 0, -1, 0,   1, 0, 0, -0.5,   0, 0, 0, 1};
  return c;
}
}  // namespace

TEST_CASE("project_to_camera lands hand-placed points on their pixels", "[geometry]") {
  auto cam = front_camera();
  // p0: 10.5 m ahead -> depth 10, centre (100, 50); p1: 2 m left at depth 10 -> u = 100 - 20 = 80;
  // p2: behind the camera; p3: depth 0.9 (< 1 m); p4: far right, outside; p5: 1 m up at depth 5 -> v = 30
  at::Tensor pts = at::tensor({10.5, 0.0, 0.0, 0.0,   10.5, 2.0, 0.0, 0.0,   -5.0, 0.0, 0.0, 0.0,
                               1.4, 0.0, 0.0, 0.0,    3.0, -30.0, 0.0, 0.0,   5.5, 0.0, 1.0, 0.0},
                              at::kDouble).reshape({6, 4}).to(at::kFloat);
  auto pairs = limoe::geometry::project_to_camera(pts, cam);
  REQUIRE(pairs.size() == 3);
  CHECK(at::equal(pairs.point_index, at::tensor({0, 1, 5}, at::kLong)));
  CHECK(pairs.u[0].item<double>() == Approx(100.0));
  CHECK(pairs.v[0].item<double>() == Approx(50.0));
  CHECK(pairs.u[1].item<double>() == Approx(80.0));
  CHECK(pairs.v[2].item<double>() == Approx(30.0));
  CHECK(pairs.depth[2].item<double>() == Approx(5.0));
}

TEST_CASE("project_to_camera rejects bad shapes and cameras", "[geometry][errors]") {
  auto cam = front_camera();
  CHECK_THROWS_WITH(limoe::geometry::project_to_camera(at::zeros({3, 2}), cam), Catch::Contains("[N, >=3]"));
  cam.width = 0;
  CHECK_THROWS_WITH(limoe::geometry::project_to_camera(at::zeros({3, 4}), cam), Catch::Contains("no image size"));
}

// The voxel view: cylindrical / cubic coordinates, per-scan minimum, mean and first features,
// checked point by point against a direct computation.
#include <torch/torch.h>

#include <cmath>
#include <map>
#include <tuple>

#include "backbones/voxel_view.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;

TEST_CASE("voxel view: cylindrical coordinates, shift and features", "[backbones][views]") {
  torch::manual_seed(7);
  const int64_t n = 400;
  at::Tensor pts = torch::rand({n, 4}) * torch::tensor({8.f, 8.f, 2.f, 1.f}) - torch::tensor({4.f, 4.f, 1.f, 0.f});
  at::Tensor batch = (torch::arange(n) >= 250).to(torch::kLong);
  for (const std::string feature : {"mean", "first"}) {
    bb::VoxelViewOptions o;
    o.type = "cylindrical";
    o.size = {0.5, 20.0, 0.5};
    o.feature = feature;
    bb::VoxelView v = bb::compute_voxel_view(pts, batch, 2, 4, o);
    // Direct computation in double: (rho, phi deg, z) / size, floor, minus each scan's minimum.
    auto p = pts.to(torch::kDouble);
    auto acc = p.accessor<double, 2>();
    std::vector<std::array<int64_t, 4>> raw(n);
    std::array<std::array<int64_t, 3>, 2> mins{};
    for (auto& m : mins) m.fill(INT64_MAX);
    for (int64_t i = 0; i < n; ++i) {
      const double rho = std::sqrt(acc[i][0] * acc[i][0] + acc[i][1] * acc[i][1]);
      const double phi = std::atan2(acc[i][1], acc[i][0]) * 180.0 / M_PI;
      const int64_t b = batch[i].item<int64_t>();
      raw[i] = {b, (int64_t)std::floor(rho / 0.5), (int64_t)std::floor(phi / 20.0), (int64_t)std::floor(acc[i][2] / 0.5)};
      for (int a = 0; a < 3; ++a) mins[b][a] = std::min(mins[b][a], raw[i][a + 1]);
    }
    std::map<std::array<int64_t, 4>, std::vector<int64_t>> members;
    for (int64_t i = 0; i < n; ++i) {
      auto c = raw[i];
      for (int a = 0; a < 3; ++a) c[a + 1] -= mins[c[0]][a];
      members[c].push_back(i);
      at::Tensor got = v.coords[v.inverse[i].item<int64_t>()].to(torch::kLong);
      CHECK(torch::equal(got, torch::tensor({c[0], c[1], c[2], c[3]})));
      CHECK(torch::allclose(v.positions[i].floor().to(torch::kLong), got.slice(0, 1, 4)));
    }
    REQUIRE(v.coords.size(0) == static_cast<int64_t>(members.size()));
    for (const auto& [c, rows] : members) {
      const int64_t r = v.inverse[rows[0]].item<int64_t>();
      at::Tensor expect = feature == "mean" ? pts.index_select(0, torch::tensor(rows)).mean(0) : pts[rows[0]];
      CHECK(torch::allclose(v.feats[r], expect, 1e-5, 1e-6));
    }
    CHECK(v.coords.min().item<int>() == 0);
  }
  bb::VoxelViewOptions bad;
  bad.type = "polar";
  CHECK_THROWS_WITH(bad.validate("model.backbone.voxel"), Catch::Contains("model.backbone.voxel.type"));
}

TEST_CASE("voxel view: a size too small for the data names the config key", "[backbones][views][reliability]") {
  bb::VoxelViewOptions o;
  o.type = "cubic";
  o.json_path = "model.backbone.voxel";
  // 100 m at 1 mm is 100000 voxels along x: more than the hash's 65535.
  const at::Tensor pts = torch::tensor({{-50.f, 0.f, 0.f, 1.f}, {50.f, 0.f, 0.f, 1.f}});
  const at::Tensor batch = torch::zeros({2}, torch::kLong);
  o.size = {0.001, 0.001, 0.001};
  using Catch::Contains;
  CHECK_THROWS_WITH(bb::compute_voxel_view(pts, batch, 1, 4, o),
                    Contains("model.backbone.voxel.size") && Contains("span x from -50 to 50 m") &&
                        Contains("use a larger size"));
  // Extent 65535 voxels fits exactly; one more voxel (either end) does not.
  o.size = {0.5, 1.0, 1.0};
  const auto two_points = [](float a, float b) { return torch::tensor({{a, 0.f, 0.f, 1.f}, {b, 0.f, 0.f, 1.f}}); };
  CHECK(bb::compute_voxel_view(two_points(0.f, 32767.5f), batch, 1, 4, o).coords.size(0) == 2);
  CHECK_THROWS_WITH(bb::compute_voxel_view(two_points(0.f, 32768.f), batch, 1, 4, o), Contains("voxels 0 to 65536"));
  CHECK_THROWS_WITH(bb::compute_voxel_view(two_points(-0.5f, 32767.5f), batch, 1, 4, o), Contains("voxels -1 to 65535"));
  // Cylindrical: the message names rho / phi.
  bb::VoxelViewOptions cyl;
  cyl.size = {1e-4, 1.0, 0.1};
  CHECK_THROWS_WITH(bb::compute_voxel_view(pts, batch, 1, 4, cyl), Contains("voxel.size") && Contains("span rho"));
}

TEST_CASE("voxel view: in_channels beyond the scan's columns names the backbone key", "[backbones][views][reliability]") {
  bb::VoxelViewOptions o;
  o.json_path = "model.nets.voxel.backbone.voxel";
  const at::Tensor pts = torch::zeros({3, 4});
  const at::Tensor batch = torch::zeros({3}, torch::kLong);
  CHECK_THROWS_WITH(bb::compute_voxel_view(pts, batch, 1, 7, o),
                    Catch::Contains("model.nets.voxel.backbone.in_channels: 7, but the scans have 4 columns") &&
                        Catch::Contains("expected 1 to 4"));
  CHECK(bb::compute_voxel_view(pts, batch, 1, 4, o).feats.size(1) == 4);
}

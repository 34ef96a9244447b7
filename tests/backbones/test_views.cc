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

// Temporal data: sweep compensation against a hand transform, the synthetic world's sequences
// (nuScenes sweeps, SemanticKITTI poses) read back with consecutive frames and merged sweeps,
// and the bad inputs (a missing sweep file, missing or short poses) that must name their file.
#include <ATen/ATen.h>
#include <Eigen/Dense>

#include <nlohmann/json.hpp>

#include <filesystem>

#include "limoe/data/dataset.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/multi_sweep_scan.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/sweeps.h"
#include "limoe/data/synthetic/world.h"
#include "limoe/io/atomic_file.h"
#include "tests/support/fixtures.h"
#include "tests/support/small_world.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::data::Mat4;
using limoe::data::SyntheticOptions;
using limoe::test::SmallWorld;

Eigen::Matrix4d to_eigen(const Mat4& m) {
  Eigen::Matrix4d e;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) e(r, c) = m[r * 4 + c];
  return e;
}

// Largest distance between the rows of `got` [N, 4] and points [N, 4] moved by `t` (Eigen, double).
double max_offset(const at::Tensor& got, const at::Tensor& points, const Eigen::Matrix4d& t) {
  const auto g = got.accessor<float, 2>();
  const auto p = points.accessor<float, 2>();
  double worst = 0;
  for (int64_t i = 0; i < points.size(0); ++i) {
    const Eigen::Vector4d want = t * Eigen::Vector4d(p[i][0], p[i][1], p[i][2], 1.0);
    worst = std::max(worst, (Eigen::Vector3d(g[i][0], g[i][1], g[i][2]) - want.head<3>()).norm());
  }
  return worst;
}

}  // namespace

TEST_CASE("sweep compensation equals a hand-computed transform", "[data][temporal]") {
  // Key frame: LiDAR mounted at (1, 0, 2) turned 90° about z (its x is the ego's y); ego at
  // (100, 50, 0) in the global frame. The sweep: same mount, ego 1 m further along global x.
  const Mat4 mount{0, -1, 0, 1, 1, 0, 0, 0, 0, 0, 1, 2, 0, 0, 0, 1};
  const Mat4 key_ego{1, 0, 0, 100, 0, 1, 0, 50, 0, 0, 1, 0, 0, 0, 0, 1};
  const Mat4 sweep_ego{1, 0, 0, 101, 0, 1, 0, 50, 0, 0, 1, 0, 0, 0, 0, 1};
  const Mat4 t = limoe::data::sweep_to_key_transform(mount, key_ego, mount, sweep_ego);
  // By hand, p = (1, 0, 0) of the sweep's LiDAR: ego (0, 1, 0) + (1, 0, 2) = (1, 1, 2); global
  // (102, 51, 2); key ego (2, 1, 2); key LiDAR R^T((2, 1, 2) - (1, 0, 2)) = R^T (1, 1, 0) = (1, -1, 0).
  const at::Tensor sweep = at::tensor({1.f, 0.f, 0.f, 7.f, 0.f, 0.f, 0.f, 3.f}).view({2, 4});
  const at::Tensor key = at::tensor({5.f, 5.f, 5.f, 1.f}).view({1, 4});
  const limoe::data::MultiSweep m = limoe::data::merge_sweeps(key, "key.bin", {{sweep, t, 0.25, "sweep.bin"}});
  REQUIRE(m.points.sizes() == at::IntArrayRef({3, 4}));
  CHECK(m.key_points == 1);
  CHECK(m.sweeps_used == 1);
  CHECK(m.sources == std::vector<std::string>{"key.bin", "sweep.bin"});
  const auto p = m.points.accessor<float, 2>();
  CHECK(p[0][0] == 5.f);  // the key frame's points first, untouched
  CHECK(p[1][0] == Approx(1.0).margin(1e-5));
  CHECK(p[1][1] == Approx(-1.0).margin(1e-5));
  CHECK(p[1][2] == Approx(0.0).margin(1e-5));
  CHECK(p[1][3] == 7.f);  // intensity kept
  // (0, 0, 0) of the sweep: ego (1, 0, 2), global (102, 50, 2), key ego (2, 0, 2), LiDAR R^T (1, 0, 0) = (0, -1, 0).
  CHECK(p[2][0] == Approx(0.0).margin(1e-5));
  CHECK(p[2][1] == Approx(-1.0).margin(1e-5));
  CHECK(p[2][2] == Approx(0.0).margin(1e-5));
  CHECK(at::equal(m.time_lag, at::tensor({0.f, 0.25f, 0.25f})));
  CHECK_THROWS_WITH(limoe::data::merge_sweeps(key, "key.bin", {{sweep, t, -1.0, "late.bin"}}),
                    Catch::Contains("late.bin") && Catch::Contains("time lag"));
  CHECK_THROWS_WITH(limoe::data::merge_sweeps(key, "key.bin", {{sweep.narrow(1, 0, 3), t, 0.1, "three.bin"}}),
                    Catch::Contains("three.bin") && Catch::Contains("[N, 4]"));
}

TEST_CASE("synthetic nuScenes sequence: consecutive key frames and compensated sweeps", "[data][temporal][nuscenes]") {
  const fs::path root = limoe::test::scratch_dir("temporal_nuscenes");
  const SyntheticOptions o = SmallWorld("nuscenes-like", 31).cameras(1).scans_per_scene(3).sweeps(2).options();
  limoe::data::write_nuscenes_layout(o, root.string(), 4);  // scene 0: scans 0-2, scene 1: scan 3
  limoe::data::NuScenesOptions no;
  no.root = root.string();
  no.label_map = "synthetic";
  no.cameras = {"CAM_FRONT"};
  const limoe::data::NuScenesDataset ds(no);
  REQUIRE(ds.size() == 4);
  CHECK_FALSE(ds.neighbour(0, -1).has_value());
  CHECK(ds.neighbour(0, 1) == std::optional<size_t>(1));
  CHECK(ds.neighbour(0, 2) == std::optional<size_t>(2));
  CHECK(ds.neighbour(2, -1) == std::optional<size_t>(1));
  CHECK_FALSE(ds.neighbour(2, 1).has_value());  // scene 1 starts at scan 3
  CHECK_FALSE(ds.neighbour(3, -1).has_value());

  const limoe::data::SyntheticWorld world([&] { auto x = o; x.convention = "nuscenes"; return x; }());
  // Scan 0 starts its scene: no earlier record; its dense cloud is the key frame alone.
  const auto first = ds.sweeps(0, 5);
  CHECK(first.sweeps_used == 0);
  CHECK(first.points.size(0) == world.generate_frame(0).num_points());
  // Scan 2's chain: its sweeps 1, 2, then key frame 1, then scan 1's sweeps 1, 2 (then key frame 0).
  const auto m = ds.sweeps(2, 5);
  REQUIRE(m.sweeps_used == 5);
  const limoe::data::SyntheticFrame key = world.generate_frame(2);
  const std::vector<limoe::data::SyntheticFrame> parts{world.generate_sweep(2, 1), world.generate_sweep(2, 2),
                                                       world.generate_frame(1), world.generate_sweep(1, 1),
                                                       world.generate_sweep(1, 2)};
  const std::vector<float> lags{0.05f, 0.10f, 0.5f, 0.55f, 0.6f};
  int64_t row = key.num_points();
  CHECK(m.key_points == row);
  // The reference chain with Eigen from the in-memory poses (the ego z the writer stores is 0).
  auto ego = [](const limoe::data::SyntheticFrame& f) {
    Eigen::Matrix4d e = to_eigen(f.ego_to_global);
    e(2, 3) = 0;
    return e;
  };
  const Eigen::Matrix4d key_from_global = (ego(key) * to_eigen(key.lidar_to_ego)).inverse();
  for (size_t k = 0; k < parts.size(); ++k) {
    INFO("part " << k);
    const auto& f = parts[k];
    const at::Tensor raw = at::from_blob(const_cast<float*>(f.points.data()), {f.num_points(), 4}, at::kFloat);
    const at::Tensor got = m.points.narrow(0, row, f.num_points());
    CHECK(max_offset(got, raw, key_from_global * ego(f) * to_eigen(f.lidar_to_ego)) < 1e-3);
    CHECK(at::allclose(m.time_lag.narrow(0, row, f.num_points()), at::full({f.num_points()}, lags[k]), 0, 1e-5));
    row += f.num_points();
  }
  CHECK(row == m.points.size(0));
  // Physically: the ego drives ~8 m/s, so scan 1's sweep 1 (0.55 s before the key frame) is
  // ~4 m off until compensated; after it, its points above the ground lie on the key frame's
  // surfaces (median nearest-neighbour distance; ground points slide along the road either way).
  const at::Tensor key_xyz = m.points.narrow(0, 0, m.key_points).narrow(1, 0, 3);
  const auto& old = parts[3];
  int64_t off = m.key_points;
  for (size_t k = 0; k < 3; ++k) off += parts[k].num_points();
  const at::Tensor old_raw = at::from_blob(const_cast<float*>(old.points.data()), {old.num_points(), 4}, at::kFloat);
  const at::Tensor above = old_raw.select(1, 2).gt(-1.0).nonzero().view({-1});  // LiDAR at 1.84 m
  REQUIRE(above.size(0) > 100);
  auto median_nn = [&](const at::Tensor& xyz) {
    return std::get<0>(at::cdist(xyz.index_select(0, above), key_xyz).min(1)).median().item<double>();
  };
  const double compensated = median_nn(m.points.narrow(0, off, old.num_points()).narrow(1, 0, 3));
  const double raw_nn = median_nn(old_raw.narrow(1, 0, 3));
  INFO("median NN compensated " << compensated << " m, raw " << raw_nn << " m");
  CHECK(compensated < 0.5 * raw_nn);

  // A sweep file that went missing: the error names it.
  fs::path missing;
  for (const auto& e : fs::directory_iterator(root / "sweeps" / "LIDAR_TOP")) missing = e.path();
  fs::remove(missing);
  bool named = false;
  for (size_t i = 0; i < ds.size(); ++i) {
    try {
      ds.sweeps(i, 5);
    } catch (const std::runtime_error& e) {
      named = named || std::string(e.what()).find(missing.string()) != std::string::npos;
    }
  }
  CHECK(named);
}

TEST_CASE("synthetic SemanticKITTI sequence: poses.txt, consecutive scans, scene cuts", "[data][temporal][kitti]") {
  const fs::path root = limoe::test::scratch_dir("temporal_kitti");
  const SyntheticOptions o = SmallWorld("kitti-like", 5).scans_per_scene(3).options();
  limoe::data::write_kitti_layout(o, root.string(), 4, "00");  // a scene cut between scans 2 and 3
  const fs::path seq = root / "sequences" / "00";
  REQUIRE(fs::exists(seq / "poses.txt"));
  REQUIRE(fs::exists(seq / "times.txt"));
  limoe::data::KittiOptions ko;
  ko.root = root.string();
  ko.label_map = "synthetic";
  ko.cameras.clear();
  const limoe::data::KittiDataset ds(ko);
  REQUIRE(ds.size() == 4);
  CHECK(ds.neighbour(1, 1) == std::optional<size_t>(2));
  CHECK(ds.neighbour(1, -1) == std::optional<size_t>(0));
  CHECK_FALSE(ds.neighbour(2, 1).has_value());  // times.txt jumps by an hour: a new drive
  CHECK_FALSE(ds.neighbour(3, -1).has_value());
  CHECK(ds.get(2).ego_pose.has_value());

  const limoe::data::SyntheticWorld world([&] { auto x = o; x.convention = "kitti"; return x; }());
  const auto m = ds.sweeps(2, 3);
  REQUIRE(m.sweeps_used == 2);  // scans 1 and 0; the sequence starts before a third
  const auto key = world.generate_frame(2);
  const Eigen::Matrix4d key_from_world = (to_eigen(key.ego_to_global) * to_eigen(key.lidar_to_ego)).inverse();
  int64_t row = key.num_points();
  for (int64_t j : {1, 0}) {
    const auto f = world.generate_frame(j);
    const at::Tensor raw = at::from_blob(const_cast<float*>(f.points.data()), {f.num_points(), 4}, at::kFloat);
    CHECK(max_offset(m.points.narrow(0, row, f.num_points()), raw,
                     key_from_world * to_eigen(f.ego_to_global) * to_eigen(f.lidar_to_ego)) < 1e-3);
    CHECK(m.time_lag[row].item<float>() == Approx(0.1 * static_cast<double>(2 - j)).margin(1e-5));
    row += f.num_points();
  }
  CHECK(ds.sweeps(3, 2).sweeps_used == 0);  // first scan of the second drive

  // Without poses.txt, scans still read, and asking for sweeps names the missing file.
  fs::rename(seq / "poses.txt", seq / "poses.bak");
  const limoe::data::KittiDataset no_poses(ko);
  CHECK_FALSE(no_poses.get(1).ego_pose.has_value());
  CHECK(no_poses.sweeps(1, 0).sweeps_used == 0);
  CHECK_THROWS_WITH(no_poses.sweeps(1, 1), Catch::Contains((seq / "poses.txt").string()) && Catch::Contains("not found"));
  // A poses.txt shorter than the sequence fails when the dataset opens, naming it.
  limoe::io::write_text_atomically((seq / "poses.txt").string(), "1 0 0 0 0 1 0 0 0 0 1 0\n");
  CHECK_THROWS_WITH(limoe::data::KittiDataset(ko), Catch::Contains("poses.txt") && Catch::Contains("needs line 2"));
  limoe::io::write_text_atomically((seq / "poses.txt").string(), "1 0 0 0 0 1 0 0 0 0 1\n");
  CHECK_THROWS_WITH(limoe::data::KittiDataset(ko), Catch::Contains("poses.txt: line 1") && Catch::Contains("12 numbers"));
}

TEST_CASE("nuScenes sweeps: a dangling sample_data prev link names its record", "[data][temporal][nuscenes]") {
  const fs::path root = limoe::test::scratch_dir("temporal_nuscenes_bad");
  const SyntheticOptions o = SmallWorld("nuscenes-like", 2).scans_per_scene(2).options();
  limoe::data::write_nuscenes_layout(o, root.string(), 2);
  const fs::path sd = root / "v1.0-mini" / "sample_data.json";
  nlohmann::json rows = nlohmann::json::parse(limoe::io::read_file(sd.string()));
  REQUIRE(rows[1]["is_key_frame"].get<bool>());  // scan 1's LiDAR record (no cameras, no sweeps)
  const std::string token = rows[1]["token"];
  rows[1]["prev"] = "no-such-token";
  limoe::io::write_text_atomically(sd.string(), rows.dump());
  limoe::data::NuScenesOptions no;
  no.root = root.string();
  no.label_map = "synthetic";
  no.cameras.clear();
  const limoe::data::NuScenesDataset ds(no);  // tables load: links resolve only when walked
  CHECK(ds.sweeps(1, 0).sweeps_used == 0);
  CHECK_THROWS_WITH(ds.sweeps(1, 1), Catch::Contains("sample_data.json: record " + token) &&
                                         Catch::Contains("no-such-token"));
}

TEST_CASE("with_earlier_sweeps: the multi-sweep input of the downstream stages", "[data][temporal][sweeps]") {
  const fs::path root = limoe::test::scratch_dir("temporal_sweep_input");
  const SyntheticOptions o = SmallWorld("nuscenes-like", 41).scans_per_scene(2).sweeps(2).options();
  limoe::data::write_nuscenes_layout(o, root.string(), 2);
  limoe::data::DatasetSpec spec;
  spec.root = root.string();
  spec.label_map = "synthetic";
  spec.cameras = {"none"};
  spec.load_images = false;
  const auto ds = limoe::data::open_dataset(spec);
  const limoe::data::SyntheticWorld world([&] { auto x = o; x.convention = "nuscenes"; return x; }());
  // Key frame 1: its sweeps 1 and 2 (0.05 s, 0.10 s before), then key frame 0 (0.5 s before).
  const limoe::data::SweepScan s = limoe::data::with_earlier_sweeps(*ds, 1, 3, 99);
  const limoe::data::Scan plain = ds->get(1);
  const limoe::data::SyntheticFrame key = world.generate_frame(1);
  const std::vector<limoe::data::SyntheticFrame> parts{world.generate_sweep(1, 1), world.generate_sweep(1, 2),
                                                       world.generate_frame(0)};
  const std::vector<float> lags{0.05f, 0.10f, 0.5f};
  CHECK(s.sweeps_used == 3);
  CHECK(s.key_points == key.num_points());
  CHECK(s.key_points == plain.num_points());
  REQUIRE(s.scan.points.size(1) == limoe::data::multi_sweep_columns(3));
  REQUIRE(s.scan.points.size(1) == 5);
  int64_t total = key.num_points();
  for (const auto& f : parts) total += f.num_points();
  REQUIRE(s.scan.points.size(0) == total);
  // Key frame rows: the plain scan's points, time lag 0, labels as read.
  CHECK(at::equal(s.scan.points.narrow(0, 0, s.key_points).narrow(1, 0, 4), plain.points));
  CHECK(s.scan.points.narrow(0, 0, s.key_points).select(1, 4).abs().max().item<float>() == 0.0f);
  REQUIRE(s.scan.labels.defined());
  CHECK(at::equal(s.scan.labels.narrow(0, 0, s.key_points), plain.labels));
  CHECK(s.scan.labels.narrow(0, s.key_points, total - s.key_points).eq(99).all().item<bool>());
  CHECK_FALSE(s.scan.ring.defined());
  // Sweep rows: moved into the key frame's LiDAR frame by the poses (Eigen, double; the ego z the
  // writer stores is 0), intensity kept, time lag in column 4.
  auto ego = [](const limoe::data::SyntheticFrame& f) {
    Eigen::Matrix4d e = to_eigen(f.ego_to_global);
    e(2, 3) = 0;
    return e;
  };
  const Eigen::Matrix4d key_from_global = (ego(key) * to_eigen(key.lidar_to_ego)).inverse();
  int64_t row = s.key_points;
  for (size_t k = 0; k < parts.size(); ++k) {
    INFO("part " << k);
    const auto& f = parts[k];
    const at::Tensor raw = at::from_blob(const_cast<float*>(f.points.data()), {f.num_points(), 4}, at::kFloat);
    const at::Tensor got = s.scan.points.narrow(0, row, f.num_points()).narrow(1, 0, 4).contiguous();
    CHECK(max_offset(got, raw, key_from_global * ego(f) * to_eigen(f.lidar_to_ego)) < 1e-3);
    CHECK(at::allclose(got.select(1, 3), raw.select(1, 3)));
    CHECK(at::allclose(s.scan.points.narrow(0, row, f.num_points()).select(1, 4), at::full({f.num_points()}, lags[k]), 0, 1e-5));
    row += f.num_points();
  }
  // Fewer earlier frames than asked: all there are (key frame 0 starts its scene).
  CHECK(limoe::data::with_earlier_sweeps(*ds, 0, 10, 99).sweeps_used == 0);
  CHECK_THROWS_WITH(limoe::data::with_earlier_sweeps(*ds, 1, 0, 99), Catch::Contains("sweeps must be >= 1"));
}

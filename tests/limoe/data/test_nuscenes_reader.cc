// nuScenes reader: the real .pcd.bin files, the real demo key frame and its calibration (docs/fixtures.md
// §1.3 counts), the v1.0 table reader on the Lyft tables, and a small hand-checkable layout.
#include <ATen/ATen.h>
#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

#include "limoe/data/image_io.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/nuscenes_tables.h"
#include "limoe/data/rigid_transform.h"
#include "limoe/geometry/camera_projection.h"
#include "tests/limoe/data/reader_test_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;
using Catch::Contains;
using limoe::data::NuScenesDataset;
using limoe::data::NuScenesOptions;
using limoe::test::fixture;
using nlohmann::json;

namespace {

const char* kDemoLidar = "mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin";
const char* kDemoCalib = "mmdet3d/derived/nuscenes_demo_ca9a282c_calib.json";
const std::map<std::string, int64_t> kPointsPerCamera{{"CAM_FRONT", 3053}, {"CAM_FRONT_RIGHT", 3076},
                                                      {"CAM_FRONT_LEFT", 3696}, {"CAM_BACK", 4820},
                                                      {"CAM_BACK_LEFT", 4089}, {"CAM_BACK_RIGHT", 3369}};

json read_json(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

Eigen::Matrix4d eigen4(const json& rows) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = rows.at(r).at(c).get<double>();
  return m;
}

// Pose record {translation, rotation [w,x,y,z]} from a 4x4 (Eigen's matrix -> quaternion).
void pose_fields(json& rec, const Eigen::Matrix4d& m) {
  const Eigen::Quaterniond q(Eigen::Matrix3d(m.block<3, 3>(0, 0)));
  rec["translation"] = {m(0, 3), m(1, 3), m(2, 3)};
  rec["rotation"] = {q.w(), q.x(), q.y(), q.z()};
}

// docs/formats.md 2.5 step by step with Eigen's quaternions: lidar -> ego -> global -> ego(t_C) -> camera.
Eigen::Vector3d chain_reference(const Eigen::Vector3d& p, const json& cs_l, const json& pose_l, const json& pose_c,
                                const json& cs_c) {
  auto rot = [](const json& r) {
    const auto q = r["rotation"].get<std::vector<double>>();
    return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  };
  auto tr = [](const json& r) {
    const auto t = r["translation"].get<std::vector<double>>();
    return Eigen::Vector3d(t[0], t[1], t[2]);
  };
  const Eigen::Vector3d e1 = rot(cs_l) * p + tr(cs_l);
  const Eigen::Vector3d g = rot(pose_l) * e1 + tr(pose_l);
  const Eigen::Vector3d e2 = rot(pose_c).transpose() * (g - tr(pose_c));
  return rot(cs_c).transpose() * (e2 - tr(cs_c));
}

}  // namespace

TEST_CASE("nuScenes .pcd.bin: 34 688 points, rings tile 0..31 with 1084 points each", "[data][nuscenes][fixture]") {
  const auto s = limoe::data::read_nuscenes_pcd_bin(fixture(kDemoLidar).string());
  REQUIRE(s.num_points() == 34688);
  REQUIRE(s.points.size(1) == 4);
  REQUIRE(s.ring.scalar_type() == at::kLong);
  CHECK(at::equal(s.ring, at::arange(32, at::kLong).repeat({1084})));
  CHECK(at::equal(at::bincount(s.ring), at::full({32}, 1084, at::kLong)));
  CHECK(s.points[0][0].item<float>() == Approx(-3.124).margin(1e-3));
  CHECK(s.points[0][1].item<float>() == Approx(-0.434).margin(1e-3));
  CHECK(s.points[0][2].item<float>() == Approx(-1.867).margin(1e-3));
  CHECK(s.points[0][3].item<float>() == 4.0f);
  CHECK(s.points.select(1, 3).min().item<float>() >= 0.0f);
  CHECK(s.points.select(1, 3).max().item<float>() <= 255.0f);
  CHECK((s.points.slice(1, 0, 3).norm(2, 1) < 1e-3).sum().item<int64_t>() == 8);  // points at the origin

  const auto t = limoe::data::read_nuscenes_pcd_bin(fixture(
      "mmdet3d/tests/data/nuscenes/samples/LIDAR_TOP/n015-2018-08-02-17-16-37+0800__LIDAR_TOP__1533201470948018.pcd.bin").string());
  REQUIRE(t.num_points() == 100);
  CHECK(at::equal(t.ring, at::arange(100, at::kLong).remainder(32)));
}

TEST_CASE("demo key frame: points per camera from the derived calibration match MANIFEST", "[data][nuscenes][projection][fixture]") {
  const auto scan = limoe::data::read_nuscenes_pcd_bin(fixture(kDemoLidar).string());
  const auto cams = limoe::test::nuscenes_demo_cameras(fixture(kDemoCalib), 1600, 900);
  REQUIRE(cams.size() == 6);
  at::Tensor seen = at::zeros({scan.num_points()}, at::kBool);
  for (const auto& c : cams) {
    INFO(c.name);
    const auto pairs = limoe::geometry::project_to_camera(scan.points, c, 1.0, 1.0);
    CHECK(pairs.size() == kPointsPerCamera.at(c.name));
    seen.index_fill_(0, pairs.point_index, true);
  }
  CHECK(seen.sum().item<int64_t>() == 20180);
  const at::Tensor front = limoe::data::read_image_rgb(
      fixture("mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__CAM_FRONT__1532402927612460.jpg").string());
  CHECK(front.sizes() == at::IntArrayRef({900, 1600, 3}));
}

TEST_CASE("demo key frame read through v1.0 tables rebuilt from its calibration", "[data][nuscenes][fixture]") {
  // Tables written from mmdet3d's matrices (poses as quaternions); the ego pose at each camera's
  // time is solved from lidar2cam = inv(cam2ego)·inv(E_c)·E_l·lidar2ego. Data files are symlinks.
  const json calib = read_json(fixture(kDemoCalib));
  const fs::path root = limoe::test::scratch_dir("nuscenes_demo_tables");
  const fs::path tables = root / "v1.0-mini";
  fs::create_directories(tables);
  const Eigen::Matrix4d L = eigen4(calib["lidar"]["lidar2ego"]);
  const Eigen::Matrix4d El = eigen4(calib["ego2global_at_lidar_time"]);
  json sensor = json::array(), cs = json::array(), ego = json::array(), sd = json::array();
  auto add = [&](const std::string& channel, const std::string& modality, const Eigen::Matrix4d& to_ego,
                 const Eigen::Matrix4d& ego_pose, const json& intrinsic, const fs::path& file, int64_t w, int64_t h) {
    sensor.push_back({{"token", "s_" + channel}, {"channel", channel}, {"modality", modality}});
    json c{{"token", "cs_" + channel}, {"sensor_token", "s_" + channel}, {"camera_intrinsic", intrinsic}};
    pose_fields(c, to_ego);
    cs.push_back(c);
    json e{{"token", "ep_" + channel}, {"timestamp", 0}};
    pose_fields(e, ego_pose);
    ego.push_back(e);
    const std::string rel = "samples/" + channel + "/" + file.filename().string();
    fs::create_directories((root / rel).parent_path());
    fs::create_symlink(file, root / rel);
    sd.push_back({{"token", "sd_" + channel}, {"sample_token", "ca9a282c"}, {"ego_pose_token", "ep_" + channel},
                  {"calibrated_sensor_token", "cs_" + channel}, {"filename", rel}, {"fileformat", "x"},
                  {"width", w}, {"height", h}, {"timestamp", 0}, {"is_key_frame", true}});
  };
  add("LIDAR_TOP", "lidar", L, El, json::array(), fixture(kDemoLidar), 0, 0);
  for (const auto& [name, c] : calib["cameras"].items()) {
    const Eigen::Matrix4d C = eigen4(c["cam2ego"]);
    const Eigen::Matrix4d Ec = El * L * eigen4(c["lidar2cam"]).inverse() * C.inverse();
    add(name, "camera", C, Ec, c["cam2img"], fixture("mmdet3d/derived") / c["img_path"].get<std::string>(), 1600, 900);
  }
  limoe::test::write_text(tables / "sensor.json", sensor.dump());
  limoe::test::write_text(tables / "calibrated_sensor.json", cs.dump());
  limoe::test::write_text(tables / "ego_pose.json", ego.dump());
  limoe::test::write_text(tables / "sample_data.json", sd.dump());
  limoe::test::write_text(tables / "sample.json",
                          json::array({{{"token", "ca9a282c"}, {"timestamp", 0}, {"scene_token", "x"}}}).dump());

  NuScenesOptions o;
  o.root = root.string();
  NuScenesDataset ds(o);
  REQUIRE(ds.size() == 1);
  CHECK(ds.id(0) == "ca9a282c");
  // One key frame, no sweeps on record: temporal input degrades to the key sweep alone.
  const auto dense = ds.sweeps(0, 9);
  CHECK(dense.sweeps_used == 0);
  CHECK(dense.points.size(0) == 34688);
  CHECK(dense.time_lag.abs().max().item<float>() == 0.f);
  CHECK_FALSE(ds.neighbour(0, 1).has_value());
  CHECK_FALSE(ds.neighbour(0, -1).has_value());
  const auto scan = ds.get(0);
  REQUIRE(scan.num_points() == 34688);
  CHECK_FALSE(scan.has_labels());  // no lidarseg table
  REQUIRE(scan.ego_pose.has_value());
  CHECK((*scan.ego_pose)[3] == Approx(411.3039245605469));
  REQUIRE(scan.cameras.size() == 6);
  for (const auto& c : scan.cameras) {
    INFO(c.name);
    CHECK(c.image.sizes() == at::IntArrayRef({900, 1600, 3}));
    const Eigen::Matrix4d want = eigen4(calib["cameras"][c.name]["lidar2cam"]);
    for (int i = 0; i < 16; ++i) CHECK(c.lidar_to_cam[i] == Approx(want(i / 4, i % 4)).margin(2e-5));
    CHECK(limoe::geometry::project_to_camera(scan.points, c, 1.0, 1.0).size() == kPointsPerCamera.at(c.name));
  }
}

TEST_CASE("v1.0 table reader on the Lyft tables: join, keys, transform chain, missing lidar file", "[data][nuscenes][lyft][fixture]") {
  const fs::path dir = fixture("mmdet3d/tests/data/lyft/v1.01-train/v1.01-train");
  const auto t = limoe::data::NuScenesTables::load(dir.string());
  REQUIRE(t.samples().size() == 1);
  CHECK(t.num_sample_data() == 10);
  CHECK_FALSE(t.has_lidarseg_table());
  const std::string sample = "199e3146d98e6a2047bafbc222b92f5b67c4640a69b0d1d35b710242de816679";
  CHECK(t.samples()[0].token == sample);
  const auto& kf = t.keyframes(sample);
  CHECK(kf.size() == 10);
  for (const char* ch : {"LIDAR_TOP", "LIDAR_FRONT_LEFT", "LIDAR_FRONT_RIGHT", "CAM_FRONT", "CAM_FRONT_ZOOMED",
                         "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT"})
    CHECK(kf.count(ch) == 1);
  const auto& lidar_sd = t.sample_data(kf.at("LIDAR_TOP"));
  CHECK(t.sensor_of(lidar_sd).modality == "lidar");
  CHECK(lidar_sd.fileformat == "bin");
  CHECK(t.sensor_of(t.sample_data(kf.at("CAM_BACK"))).modality == "camera");

  NuScenesOptions o;
  o.root = dir.parent_path().string();
  o.version = "v1.01-train";
  o.load_images = false;
  NuScenesDataset ds(o);
  REQUIRE(ds.size() == 1);
  const auto f = ds.frame(0);
  CHECK(f.lidar_path == (dir.parent_path() / "lidar/host-a101_lidar1_1240710385903083166.bin").string());
  CHECK(f.lidarseg_path.empty());
  CHECK_THROWS_WITH(ds.get(0), Contains("lidar/host-a101_lidar1_1240710385903083166.bin") && Contains("not found"));

  // Independent reference: the raw JSON records and Eigen's quaternions, one hop at a time.
  std::map<std::string, json> by_token;
  for (const char* table : {"sample_data", "calibrated_sensor", "ego_pose", "sensor"})
    for (const auto& r : read_json(dir / (std::string(table) + ".json"))) by_token[r["token"].get<std::string>()] = r;
  const json& l = by_token.at(f.lidar_token);
  const json& cs_l = by_token.at(l["calibrated_sensor_token"].get<std::string>());
  const json& pose_l = by_token.at(l["ego_pose_token"].get<std::string>());
  const auto ql = pose_l["rotation"].get<std::vector<double>>();
  const Eigen::Matrix3d r_pose = Eigen::Quaterniond(ql[0], ql[1], ql[2], ql[3]).normalized().toRotationMatrix();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) CHECK(f.ego_to_global[r * 4 + c] == Approx(r_pose(r, c)).margin(1e-12));
    CHECK(f.ego_to_global[r * 4 + 3] == Approx(pose_l["translation"][r].get<double>()).margin(1e-9));
  }
  REQUIRE(f.cameras.size() == 6);
  const std::vector<Eigen::Vector3d> probes{{10, 2, -1}, {-30, 5, 2}, {0.5, -40, 0}, {3, 3, 3}};
  for (const auto& cam : f.cameras) {
    INFO(cam.name);
    const json& c = by_token.at(kf.at(cam.name));
    const json& cs_c = by_token.at(c["calibrated_sensor_token"].get<std::string>());
    const json& pose_c = by_token.at(c["ego_pose_token"].get<std::string>());
    CHECK(cam.width == 1920);
    CHECK(cam.height == 1080);
    CHECK(cam.intrinsics[0] == cs_c["camera_intrinsic"][0][0].get<double>());
    CHECK(cam.intrinsics[5] == cs_c["camera_intrinsic"][1][2].get<double>());
    for (const auto& p : probes) {
      const Eigen::Vector3d want = chain_reference(p, cs_l, pose_l, pose_c, cs_c);
      const auto got = limoe::data::mat4_apply(cam.lidar_to_cam, {p.x(), p.y(), p.z()});
      for (int k = 0; k < 3; ++k) CHECK(got[k] == Approx(want[k]).margin(1e-9));
    }
  }
}

TEST_CASE("a written nuScenes layout reads lidarseg, masks and the moving-ego chain", "[data][nuscenes]") {
  const auto tiny = limoe::test::write_tiny_nuscenes(limoe::test::scratch_dir("tiny_nuscenes"));
  NuScenesOptions o;
  o.root = tiny.root.string();
  o.cameras = {"CAM_FRONT"};
  NuScenesDataset ds(o);
  REQUIRE(ds.size() == 2);
  CHECK(ds.id(1) == "sample1");
  CHECK(ds.label_map().name == "nuscenes");
  for (size_t i = 0; i < 2; ++i) {
    INFO("sample " << i);
    const auto s = ds.get(i);
    REQUIRE(s.num_points() == 64);
    CHECK(s.id == tiny.sample_tokens[i]);
    CHECK(at::equal(s.ring, at::arange(64, at::kLong).remainder(32)));
    CHECK(s.points[5][3].item<float>() == 5.0f);
    // lidarseg 17 car, 24 driveable_surface, 0 noise, 30 vegetation -> 3, 10, 16 (ignore), 15
    REQUIRE(s.has_labels());
    CHECK(at::equal(s.labels.slice(0, 0, 8), at::tensor({3, 10, 16, 15, 3, 10, 16, 15}, at::kLong)));
    REQUIRE(s.ego_pose.has_value());
    CHECK((*s.ego_pose)[3] == Approx(10.0 + 5.0 * i));
    REQUIRE(s.cameras.size() == 1);
    const auto& c = s.cameras[0];
    CHECK(c.token == "sd_cam" + std::to_string(i));  // the camera's sample_data token
    CHECK(at::equal(c.image[3][3], at::tensor({200 + static_cast<int>(i), 0, 7}, at::kByte)));
    CHECK(c.class_mask[0][0].item<int64_t>() == 3);
    CHECK(c.class_mask[63][127].item<int64_t>() == 10);
    // LiDAR (-2, 19, -0.3) -> global (x_ego + 20, 2, 1.5) -> camera (-2, 0, 18): the ego moved 0.5 m
    // between LiDAR and camera time, so the camera is 0.5 m closer than the static chain says.
    const auto pc = limoe::data::mat4_apply(c.lidar_to_cam, {-2.0, 19.0, -0.3});
    CHECK(pc[0] == Approx(-2.0).margin(1e-6));
    CHECK(pc[1] == Approx(0.0).margin(1e-6));
    CHECK(pc[2] == Approx(18.0).margin(1e-6));
    const auto pairs = limoe::geometry::project_to_camera(s.points.slice(0, 0, 1), c, 1.0, 1.0);
    REQUIRE(pairs.size() == 1);
    CHECK(pairs.u[0].item<double>() == Approx(64.0 - 200.0 / 18.0).margin(1e-4));
    CHECK(pairs.v[0].item<double>() == Approx(32.0).margin(1e-4));
  }
  o.load_labels = false;
  o.load_images = false;
  const auto lite = NuScenesDataset(o).get(0);
  CHECK_FALSE(lite.has_labels());
  CHECK_FALSE(lite.cameras[0].image.defined());
  CHECK(lite.cameras[0].width == 128);
}

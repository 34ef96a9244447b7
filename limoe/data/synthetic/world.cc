// SyntheticWorld: presets, the sensor rig (LiDAR and camera mounts on the ego), the timing of one
// scan, and the conversion of a generated frame into the conventions of a dataset and a Scan.
#include "limoe/data/synthetic/world.h"

#include <ATen/ATen.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "limoe/data/synthetic/camera.h"
#include "limoe/data/synthetic/classes.h"
#include "limoe/data/synthetic/lidar.h"
#include "limoe/data/synthetic/rng.h"
#include "limoe/data/synthetic/scene.h"
#include "limoe/data/synthetic/tracer.h"

namespace limoe::data {
namespace {

namespace syn = synthetic;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

struct CameraMount {
  const char* channel;
  double yaw_deg, pitch_deg, hfov_deg;
  int offset_ms;  // nominal time of the exposure relative to the LiDAR (nuScenes convention)
};
// The nuScenes channel layout (ego frame: x forward, y left, z up); the back camera is wider.
constexpr CameraMount kMounts[6] = {
    {"CAM_FRONT", 0, 1.0, 70, -22},      {"CAM_FRONT_RIGHT", -55, 1.0, 70, -36},
    {"CAM_BACK_RIGHT", -110, 1.0, 70, -45}, {"CAM_BACK", 180, 0.5, 100, 41},
    {"CAM_BACK_LEFT", 110, 1.0, 70, 30},  {"CAM_FRONT_LEFT", 55, 1.0, 70, 14},
};
// Cameras sit in a ring 0.3 m around the LiDAR and 0.12 m below it. On the real nuScenes rig they
// are ~0.8 m away and 0.35 m lower, and then the LiDAR on the roof sees over parked cars that hide
// the same walls from a side camera: up to 15 % of a side camera's points would land on another
// class. The ring keeps the calibration a real rotation + translation with far less parallax.
constexpr double kCameraRing = 0.25, kCameraDrop = 0.05;

constexpr int64_t kBaseTimestampUs = 1533000000000000;  // 2018-07-31, as nuScenes-era logs
constexpr int64_t kSceneSpacingUs = 3600000000;         // one hour between scenes

bool nuscenes_convention(const SyntheticOptions& o) { return o.convention == "nuscenes"; }

// Physical sensor frame (x forward) -> the convention's LiDAR frame.
syn::Rigid physical_to_output(const SyntheticOptions& o) {
  return {nuscenes_convention(o) ? syn::Mat3::rot_z(90 * kDeg) : syn::Mat3{}, {}};
}

// LiDAR mount in its physical frame: a real (slightly tilted) rotation, as calibrations are.
syn::Rigid lidar_mount(const SyntheticOptions& o) {
  return {syn::Mat3::rot_z(0.35 * kDeg) * syn::Mat3::rot_y(0.25 * kDeg) * syn::Mat3::rot_x(-0.15 * kDeg),
          {0.94, 0.0, o.lidar_height}};
}

syn::Rigid camera_mount(const SyntheticOptions& o, int c) {
  const CameraMount& m = kMounts[c];
  const double yaw = m.yaw_deg * kDeg;
  const syn::Vec3 lidar = lidar_mount(o).t;
  // Camera axes (x right, y down, z forward) of a camera looking along ego +x.
  const syn::Mat3 base{{0, 0, 1, -1, 0, 0, 0, -1, 0}};
  return {syn::Mat3::rot_z(yaw) * syn::Mat3::rot_y(m.pitch_deg * kDeg) * syn::Mat3::rot_x(0.1 * kDeg) * base,
          {lidar.x + kCameraRing * std::cos(yaw), lidar.y + kCameraRing * std::sin(yaw), lidar.z - kCameraDrop}};
}

syn::PinholeCamera pinhole(const SyntheticOptions& o, int c) {
  syn::PinholeCamera p;
  p.width = o.image_width;
  p.height = o.image_height;
  p.fx = p.fy = 0.5 * o.image_width / std::tan(0.5 * kMounts[c].hfov_deg * kDeg);
  p.cx = 0.5 * o.image_width;
  p.cy = 0.5 * o.image_height;
  return p;
}

[[noreturn]] void bad(const std::string& field, const std::string& why) {
  throw std::invalid_argument("SyntheticOptions." + field + ": " + why);
}

}  // namespace

SyntheticOptions SyntheticOptions::from_preset(const std::string& name) {
  SyntheticOptions o;
  o.preset = name;
  if (name == "nuscenes-like") return o;  // the defaults
  if (name == "kitti-like") {
    o.beams = 64;
    o.fov_up_deg = 3.0;
    o.fov_down_deg = -25.0;
    o.azimuth_steps = 2048;
    o.convention = "kitti";
    o.point_order = "ring-major";
    o.scan_period = 0.1;
    o.lidar_height = 1.73;
    return o;
  }
  throw std::invalid_argument("synthetic preset '" + name + "' is unknown (use nuscenes-like or kitti-like)");
}

void SyntheticOptions::validate() const {
  if (beams < 1 || beams > 512) bad("beams", "must be in [1, 512], got " + std::to_string(beams));
  if (!(fov_up_deg > fov_down_deg) || fov_up_deg > 89 || fov_down_deg < -89)
    bad("fov_up_deg/fov_down_deg", "need -89 <= fov_down < fov_up <= 89, got " + std::to_string(fov_up_deg) + " / " +
                                       std::to_string(fov_down_deg));
  if (azimuth_steps < 8 || azimuth_steps > 100000)
    bad("azimuth_steps", "must be in [8, 100000], got " + std::to_string(azimuth_steps));
  if (!(max_range > 1.0) || max_range > 1000) bad("max_range", "must be in (1, 1000] m, got " + std::to_string(max_range));
  if (!(range_noise >= 0) || range_noise > 1) bad("range_noise", "must be in [0, 1] m, got " + std::to_string(range_noise));
  if (!(dropout >= 0) || !(dropout < 1)) bad("dropout", "must be in [0, 1), got " + std::to_string(dropout));
  if (num_cameras < 0 || num_cameras > 6) bad("num_cameras", "must be in [0, 6], got " + std::to_string(num_cameras));
  if (image_width < 8 || image_width > 8192 || image_height < 8 || image_height > 8192)
    bad("image_width/image_height", "must be in [8, 8192], got " + std::to_string(image_width) + "x" +
                                        std::to_string(image_height));
  if (scans_per_scene < 1) bad("scans_per_scene", "must be >= 1, got " + std::to_string(scans_per_scene));
  if (convention != "kitti" && convention != "nuscenes") bad("convention", "must be kitti or nuscenes, got '" + convention + "'");
  if (point_order != "ring-major" && point_order != "column-major")
    bad("point_order", "must be ring-major or column-major, got '" + point_order + "'");
  if (!(scan_period > 0) || scan_period > 10) bad("scan_period", "must be in (0, 10] s, got " + std::to_string(scan_period));
  if (sweeps_per_scan < 0 || sweeps_per_scan > 20)
    bad("sweeps_per_scan", "must be in [0, 20], got " + std::to_string(sweeps_per_scan));
  if (!(sweep_period > 0) || !(sweep_period * sweeps_per_scan < scan_period))
    bad("sweep_period", "must be > 0 with sweeps_per_scan * sweep_period < scan_period, got " +
                            std::to_string(sweep_period));
  if (!(lidar_height > 0.3) || lidar_height > 5) bad("lidar_height", "must be in (0.3, 5] m, got " + std::to_string(lidar_height));
}

SyntheticWorld::SyntheticWorld(SyntheticOptions options) : options_(std::move(options)) {
  options_.validate();
  label_map_ = LabelMap::load("synthetic");
  raw_to_train_.assign(syn::kNumRawClasses, label_map_.ignore_index());
  for (int raw = 0; raw < syn::kNumRawClasses; ++raw) {
    const auto it = label_map_.raw_to_train.find(raw);
    if (it == label_map_.raw_to_train.end())
      throw std::runtime_error(label_map_.path + ": synthetic raw id " + std::to_string(raw) + " (" +
                               syn::raw_class_info(raw).name + ") has no entry in the label map");
    raw_to_train_[static_cast<size_t>(raw)] = it->second;
  }
}

std::string SyntheticWorld::camera_channel(int camera) {
  if (camera < 0 || camera >= 6) throw std::out_of_range("synthetic camera index " + std::to_string(camera));
  return kMounts[camera].channel;
}

std::array<double, 9> SyntheticWorld::camera_intrinsics(int camera) const {
  camera_channel(camera);
  const syn::PinholeCamera p = pinhole(options_, camera);
  return {p.fx, 0, p.cx, 0, p.fy, p.cy, 0, 0, 1};
}

std::array<double, 16> SyntheticWorld::camera_to_ego(int camera) const {
  camera_channel(camera);
  return camera_mount(options_, camera).matrix();
}

std::array<double, 16> SyntheticWorld::lidar_to_ego() const {
  return (lidar_mount(options_) * physical_to_output(options_).inverse()).matrix();
}

SyntheticFrame SyntheticWorld::generate_frame(int64_t index) const {
  if (index < 0) throw std::invalid_argument("SyntheticWorld::generate: index must be >= 0, got " + std::to_string(index));
  return frame_at(index, 0);
}

SyntheticFrame SyntheticWorld::generate_sweep(int64_t index, int k) const {
  if (index < 0) throw std::invalid_argument("SyntheticWorld::generate_sweep: index must be >= 0, got " + std::to_string(index));
  if (index % options_.scans_per_scene == 0)
    throw std::invalid_argument("SyntheticWorld::generate_sweep: scan " + std::to_string(index) +
                                " starts its scene and has no earlier sweeps");
  if (k < 1 || k > options_.sweeps_per_scan)
    throw std::invalid_argument("SyntheticWorld::generate_sweep: sweep " + std::to_string(k) + " not in [1, " +
                                std::to_string(options_.sweeps_per_scan) + "]");
  return frame_at(index, k);
}

SyntheticFrame SyntheticWorld::frame_at(int64_t index, int sweep) const {
  const SyntheticOptions& o = options_;
  const bool nusc = nuscenes_convention(o);
  SyntheticFrame f;
  f.index = index;
  f.scene = index / o.scans_per_scene;
  f.frame_in_scene = index % o.scans_per_scene;

  syn::SceneSpec spec;
  spec.seed = syn::hash_keys(o.seed, 0x5CE7Eu, static_cast<uint64_t>(f.scene));
  spec.duration = o.scan_period * (o.scans_per_scene - 1) + 0.1;
  spec.view_range = std::max(o.max_range, 80.0) + 10.0;
  const syn::Scene scene = syn::build_scene(spec);

  // A sweep is the same sensor k * sweep_period earlier, with its own random streams.
  const double t_lidar = o.scan_period * static_cast<double>(f.frame_in_scene) - o.sweep_period * sweep;
  const int64_t scene_base_us = kBaseTimestampUs + f.scene * kSceneSpacingUs;
  f.timestamp_us = scene_base_us + std::llround(t_lidar * 1e6);
  const syn::SceneSnapshot snap(scene, t_lidar);
  const syn::Rigid ego_l = scene.ego.pose(t_lidar);
  const syn::Rigid mount = lidar_mount(o);
  const syn::Rigid to_out = physical_to_output(o);

  syn::LidarModel model;
  model.beams = o.beams;
  model.fov_up = o.fov_up_deg * kDeg;
  model.fov_down = o.fov_down_deg * kDeg;
  model.azimuth_steps = o.azimuth_steps;
  model.max_range = o.max_range;
  model.range_noise = o.range_noise;
  model.dropout = o.dropout;
  model.column_major = o.point_order == "column-major";
  const uint64_t scan_seed = sweep == 0 ? syn::hash_keys(o.seed, 0x5CA4u, static_cast<uint64_t>(index))
                                        : syn::hash_keys(o.seed, 0x5EE9u, static_cast<uint64_t>(index),
                                                         static_cast<uint64_t>(sweep));
  syn::LidarReturns ret = syn::scan_lidar(snap, model, ego_l * mount, syn::hash_keys(scan_seed, 1));

  const size_t n = ret.size();
  f.points.resize(n * 4);
  const float intensity_scale = nusc ? 255.0f : 1.0f;
  for (size_t i = 0; i < n; ++i) {
    const float* p = &ret.points[i * 4];
    float* q = &f.points[i * 4];
    if (nusc) {  // x right = -left, y forward
      q[0] = -p[1];
      q[1] = p[0];
    } else {
      q[0] = p[0];
      q[1] = p[1];
    }
    q[2] = p[2];
    q[3] = p[3] * intensity_scale;
  }
  f.ring = std::move(ret.ring);
  f.raw_labels = std::move(ret.raw_class);
  f.instances = std::move(ret.instance);
  const syn::Rigid lidar_to_ego = mount * to_out.inverse();
  f.lidar_to_ego = lidar_to_ego.matrix();
  f.ego_to_global = (scene.scene_to_global * ego_l).matrix();

  for (int c = 0; c < (sweep == 0 ? o.num_cameras : 0); ++c) {
    SyntheticCameraFrame cf;
    cf.channel = nusc ? kMounts[c].channel : "image_2";
    cf.width = o.image_width;
    cf.height = o.image_height;
    int64_t offset_us = 0;
    if (nusc) {  // exposure times scatter a little around the nominal offset, as on the real rig
      const double jitter = syn::unit_from_bits(syn::hash_keys(scan_seed, 2, static_cast<uint64_t>(c))) * 8000.0 - 4000.0;
      offset_us = kMounts[c].offset_ms * 1000 + std::llround(jitter);
    }
    cf.timestamp_us = f.timestamp_us + offset_us;
    const double t_cam = t_lidar + static_cast<double>(offset_us) * 1e-6;
    // The camera sees the street from the ego pose at its own time, but the other road users where
    // the LiDAR saw them: moved by their 30-45 ms of motion, an oncoming truck beside a side camera
    // put up to 9 % of that camera's points on the wrong class, while the ego's own motion (the
    // part the calibration chain must handle) stays exact.
    const syn::SceneSnapshot& cam_snap = snap;
    const syn::Rigid ego_c = scene.ego.pose(t_cam);
    const syn::Rigid cmount = camera_mount(o, c);
    syn::PinholeCamera cam = pinhole(o, c);
    cam.cam_to_scene = ego_c * cmount;
    syn::CameraImage img = syn::render_camera(cam_snap, cam, syn::hash_keys(scan_seed, 3, static_cast<uint64_t>(c)));
    cf.rgb = std::move(img.rgb);
    cf.mask = std::move(img.mask);
    cf.intrinsics = {cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1};
    cf.cam_to_ego = cmount.matrix();
    cf.ego_to_global = (scene.scene_to_global * ego_c).matrix();
    cf.lidar_to_cam = (cmount.inverse() * ego_c.inverse() * ego_l * lidar_to_ego).matrix();
    f.cameras.push_back(std::move(cf));
  }
  return f;
}

Scan SyntheticWorld::generate(int64_t index) const {
  SyntheticFrame f = generate_frame(index);
  const int64_t n = f.num_points();
  Scan s;
  s.points = at::empty({n, 4}, at::kFloat);
  if (n > 0) std::memcpy(s.points.data_ptr<float>(), f.points.data(), sizeof(float) * static_cast<size_t>(n) * 4);
  s.ring = at::empty({n}, at::kLong);
  s.labels = at::empty({n}, at::kLong);
  int64_t* ring = s.ring.data_ptr<int64_t>();
  int64_t* lab = s.labels.data_ptr<int64_t>();
  for (int64_t i = 0; i < n; ++i) {
    ring[i] = f.ring[static_cast<size_t>(i)];
    lab[i] = raw_to_train_[f.raw_labels[static_cast<size_t>(i)]];
  }
  for (SyntheticCameraFrame& cf : f.cameras) {
    Camera c;
    c.name = cf.channel;
    c.width = cf.width;
    c.height = cf.height;
    c.intrinsics = cf.intrinsics;
    c.lidar_to_cam = cf.lidar_to_cam;
    c.image = at::empty({cf.height, cf.width, 3}, at::kByte);
    std::memcpy(c.image.data_ptr<uint8_t>(), cf.rgb.data(), cf.rgb.size());
    c.class_mask = at::empty({cf.height, cf.width}, at::kLong);
    int64_t* m = c.class_mask.data_ptr<int64_t>();
    for (size_t i = 0; i < cf.mask.size(); ++i) m[i] = raw_to_train_[cf.mask[i]];
    s.cameras.push_back(std::move(c));
  }
  s.ego_pose = f.ego_to_global;
  s.id = "synthetic/" + std::to_string(index);
  s.source = "synthetic world (preset " + options_.preset + ", seed " + std::to_string(options_.seed) + ") scan " +
             std::to_string(index);
  return s;
}

}  // namespace limoe::data

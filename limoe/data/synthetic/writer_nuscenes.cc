// write_nuscenes_layout(): synthetic scans as a nuScenes v1.0 + lidarseg dataset (docs/formats.md §2):
// tables with deterministic tokens, a moving ego with one ego_pose per sample_data, and cameras
// whose timestamps (and renderings) differ from the LiDAR's.
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "limoe/data/synthetic/classes.h"
#include "limoe/data/synthetic/files.h"
#include "limoe/data/synthetic/geometry.h"
#include "limoe/data/synthetic/world.h"
#include "limoe/io/atomic_file.h"

namespace limoe::data {
namespace {

namespace syn = synthetic;
using nlohmann::json;
constexpr const char* kVersion = "v1.0-mini";
constexpr const char* kLidar = "LIDAR_TOP";

json translation_of(const std::array<double, 16>& m) { return json::array({m[3], m[7], m[11]}); }
json rotation_of(const std::array<double, 16>& m) {
  const auto q = syn::Rigid::from_matrix(m).r.to_quaternion();
  return json::array({q[0], q[1], q[2], q[3]});
}

std::string log_name(int64_t scene) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "syn-2018-07-31-%04lld", static_cast<long long>(scene));
  return buf;
}

}  // namespace

void write_nuscenes_layout(const SyntheticOptions& options, const std::string& root, int64_t num_scans,
                           std::function<void(int64_t, int64_t)> progress) {
  namespace fs = std::filesystem;
  if (num_scans < 0) throw std::invalid_argument("write_nuscenes_layout: num_scans must be >= 0, got " + std::to_string(num_scans));
  if (root.empty()) throw std::invalid_argument("write_nuscenes_layout: root folder is empty");
  SyntheticOptions o = options;
  o.convention = "nuscenes";
  const SyntheticWorld world(o);
  const uint64_t seed = o.seed;
  const fs::path base(root);
  const fs::path tables = base / kVersion;
  const fs::path seg_dir = base / "lidarseg" / kVersion;
  fs::create_directories(tables);
  fs::create_directories(seg_dir);
  fs::create_directories(base / "samples" / kLidar);

  // Sensors and their (static) calibration.
  std::vector<std::string> channels{kLidar};
  for (int c = 0; c < o.num_cameras; ++c) channels.push_back(SyntheticWorld::camera_channel(c));
  json sensor = json::array(), calibrated = json::array();
  std::vector<std::string> cs_token(channels.size());
  for (size_t s = 0; s < channels.size(); ++s) {
    const bool lidar = s == 0;
    const std::string st = syn::make_token(seed, "sensor", static_cast<int64_t>(s));
    cs_token[s] = syn::make_token(seed, "calibrated_sensor", static_cast<int64_t>(s));
    sensor.push_back({{"token", st}, {"channel", channels[s]}, {"modality", lidar ? "lidar" : "camera"}});
    const std::array<double, 16> pose = lidar ? world.lidar_to_ego() : world.camera_to_ego(static_cast<int>(s) - 1);
    json intrinsic = json::array();
    if (!lidar) {
      const auto k = world.camera_intrinsics(static_cast<int>(s) - 1);
      intrinsic = json::array({json::array({k[0], k[1], k[2]}), json::array({k[3], k[4], k[5]}),
                               json::array({k[6], k[7], k[8]})});
      fs::create_directories(base / "samples" / channels[s]);
    }
    calibrated.push_back({{"token", cs_token[s]}, {"sensor_token", st}, {"translation", translation_of(pose)},
                          {"rotation", rotation_of(pose)}, {"camera_intrinsic", intrinsic}});
  }

  json category = json::array();
  for (int raw = 0; raw < syn::kNumRawClasses; ++raw)
    category.push_back({{"token", syn::make_token(seed, "category", raw)},
                        {"name", syn::raw_class_info(raw).name},
                        {"description", "synthetic world raw class (configs/label_maps/synthetic.json)"},
                        {"index", raw}});

  const int64_t spp = o.scans_per_scene;
  const int64_t num_scenes = (num_scans + spp - 1) / spp;
  json log = json::array(), scene = json::array(), sample = json::array(), sample_data = json::array();
  json ego_pose = json::array(), lidarseg = json::array();
  auto sample_token = [&](int64_t i) { return syn::make_token(seed, "sample", i); };
  auto sd_token = [&](int64_t i, size_t s) { return syn::make_token(seed, "sample_data", i, static_cast<int64_t>(s)); };
  // The LiDAR chain of a scene in time order: key frame 0, then per later key frame i its sweeps
  // S..1 (earliest first) and key frame i; prev/next follow this chain as the devkit's do.
  const int sweeps = o.sweeps_per_scan;
  auto sweep_token = [&](int64_t i, int k) { return syn::make_token(seed, "sweep", i, k); };
  if (sweeps > 0) fs::create_directories(base / "sweeps" / kLidar);

  for (int64_t sc = 0; sc < num_scenes; ++sc) {
    const int64_t first = sc * spp, last = std::min(num_scans, first + spp) - 1;
    const std::string log_token = syn::make_token(seed, "log", sc);
    log.push_back({{"token", log_token}, {"logfile", log_name(sc)}, {"vehicle", "synthetic-ego"},
                   {"date_captured", "2018-07-31"}, {"location", "synthetic-street"}});
    char name[32];
    std::snprintf(name, sizeof(name), "scene-%04lld", static_cast<long long>(sc));
    scene.push_back({{"token", syn::make_token(seed, "scene", sc)}, {"log_token", log_token},
                     {"nbr_samples", last - first + 1}, {"first_sample_token", sample_token(first)},
                     {"last_sample_token", sample_token(last)}, {"name", name},
                     {"description", "synthetic street, seed " + std::to_string(seed)}});

    for (int64_t i = first; i <= last; ++i) {
      const SyntheticFrame f = world.generate_frame(i);
      const std::string prev = i > first ? sample_token(i - 1) : "", next = i < last ? sample_token(i + 1) : "";
      sample.push_back({{"token", sample_token(i)}, {"timestamp", f.timestamp_us},
                        {"scene_token", syn::make_token(seed, "scene", sc)}, {"prev", prev}, {"next", next}});
      for (size_t s = 0; s < channels.size(); ++s) {
        const bool lidar = s == 0;
        const SyntheticCameraFrame* cam = lidar ? nullptr : &f.cameras[s - 1];
        const int64_t ts = lidar ? f.timestamp_us : cam->timestamp_us;
        const std::string stem = log_name(sc) + "__" + channels[s] + "__" + std::to_string(ts);
        const std::string rel = "samples/" + channels[s] + "/" + stem + (lidar ? ".pcd.bin" : ".png");
        const std::string token = sd_token(i, s);
        const std::string ep = syn::make_token(seed, "ego_pose", i, static_cast<int64_t>(s));
        const std::array<double, 16>& pose = lidar ? f.ego_to_global : cam->ego_to_global;
        ego_pose.push_back({{"token", ep}, {"timestamp", ts}, {"rotation", rotation_of(pose)},
                            {"translation", json::array({pose[3], pose[7], 0.0})}});
        sample_data.push_back({{"token", token}, {"sample_token", sample_token(i)}, {"ego_pose_token", ep},
                               {"calibrated_sensor_token", cs_token[s]}, {"filename", rel},
                               {"fileformat", lidar ? "pcd" : "png"}, {"width", lidar ? 0 : cam->width},
                               {"height", lidar ? 0 : cam->height}, {"timestamp", ts}, {"is_key_frame", true},
                               {"prev", i > first ? (lidar && sweeps > 0 ? sweep_token(i, 1) : sd_token(i - 1, s)) : ""},
                               {"next", i < last ? (lidar && sweeps > 0 ? sweep_token(i + 1, sweeps) : sd_token(i + 1, s))
                                                 : ""}});
        if (lidar) {
          const size_t n = static_cast<size_t>(f.num_points());
          std::vector<float> rec(n * 5);
          for (size_t p = 0; p < n; ++p) {
            for (int k = 0; k < 4; ++k) rec[p * 5 + k] = f.points[p * 4 + k];
            rec[p * 5 + 4] = static_cast<float>(f.ring[p]);
          }
          syn::write_binary_atomically((base / rel).string(), rec.data(), rec.size() * sizeof(float));
          const std::string seg_rel = std::string("lidarseg/") + kVersion + "/" + token + "_lidarseg.bin";
          syn::write_binary_atomically((base / seg_rel).string(), f.raw_labels.data(), f.raw_labels.size());
          lidarseg.push_back({{"token", syn::make_token(seed, "lidarseg", i)}, {"sample_data_token", token},
                              {"filename", seg_rel}});
        } else {
          const auto png = syn::encode_png_rgb(cam->rgb, cam->width, cam->height);
          syn::write_binary_atomically((base / rel).string(), png.data(), png.size());
          const auto mask = syn::encode_png_gray(cam->mask, cam->width, cam->height);
          const std::string mask_rel = "samples/" + channels[s] + "/" + stem + ".mask.png";
          syn::write_binary_atomically((base / mask_rel).string(), mask.data(), mask.size());
        }
      }
      for (int k = 1; i > first && k <= sweeps; ++k) {
        const SyntheticFrame w = world.generate_sweep(i, k);
        const std::string rel = "sweeps/" + std::string(kLidar) + "/" + log_name(sc) + "__" + kLidar + "__" +
                                std::to_string(w.timestamp_us) + ".pcd.bin";
        const std::string ep = syn::make_token(seed, "sweep_ego_pose", i, k);
        ego_pose.push_back({{"token", ep}, {"timestamp", w.timestamp_us}, {"rotation", rotation_of(w.ego_to_global)},
                            {"translation", json::array({w.ego_to_global[3], w.ego_to_global[7], 0.0})}});
        sample_data.push_back({{"token", sweep_token(i, k)}, {"sample_token", sample_token(i)}, {"ego_pose_token", ep},
                               {"calibrated_sensor_token", cs_token[0]}, {"filename", rel}, {"fileformat", "pcd"},
                               {"width", 0}, {"height", 0}, {"timestamp", w.timestamp_us}, {"is_key_frame", false},
                               {"prev", k < sweeps ? sweep_token(i, k + 1) : sd_token(i - 1, 0)},
                               {"next", k > 1 ? sweep_token(i, k - 1) : sd_token(i, 0)}});
        std::vector<float> rec(static_cast<size_t>(w.num_points()) * 5);
        for (size_t p = 0; p < static_cast<size_t>(w.num_points()); ++p) {
          for (int c = 0; c < 4; ++c) rec[p * 5 + c] = w.points[p * 4 + c];
          rec[p * 5 + 4] = static_cast<float>(w.ring[p]);
        }
        syn::write_binary_atomically((base / rel).string(), rec.data(), rec.size() * sizeof(float));
      }
      if (progress) progress(i + 1, num_scans);
    }
  }

  auto dump = [&](const char* table, const json& rows) {
    io::write_text_atomically((tables / (std::string(table) + ".json")).string(), rows.dump(1));
  };
  dump("sensor", sensor);
  dump("calibrated_sensor", calibrated);
  dump("category", category);
  dump("log", log);
  dump("scene", scene);
  dump("ego_pose", ego_pose);
  dump("sample_data", sample_data);
  dump("lidarseg", lidarseg);
  // Tables the devkit expects to exist; the synthetic world has no boxes.
  for (const char* empty : {"attribute", "instance", "sample_annotation", "visibility", "map"}) dump(empty, json::array());
  // sample.json last: a reader that finds it finds every table it points into.
  dump("sample", sample);
}

}  // namespace limoe::data

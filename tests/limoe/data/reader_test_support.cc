// Reader test helpers (see the header).
#include "tests/limoe/data/reader_test_support.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>

#include "limoe/data/image_io.h"

namespace limoe::test {

namespace fs = std::filesystem;
using nlohmann::json;

std::map<int64_t, int64_t> id_histogram(const at::Tensor& ids) {
  std::map<int64_t, int64_t> h;
  const at::Tensor c = ids.to(at::kLong).contiguous();
  const int64_t* p = c.data_ptr<int64_t>();
  for (int64_t i = 0; i < c.numel(); ++i) ++h[p[i]];
  return h;
}

std::map<int64_t, std::string> yaml_block(const fs::path& path, const std::string& block) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  std::map<int64_t, std::string> out;
  std::string line;
  bool inside = false;
  const std::regex entry(R"(^\s+(\d+)\s*:\s*([^#]*?)\s*(#.*)?$)");
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != ' ' && line[0] != '#') {
      inside = line.rfind(block + ":", 0) == 0;
      continue;
    }
    std::smatch m;
    if (inside && std::regex_match(line, m, entry)) {
      std::string v = m[2];
      if (v.size() >= 2 && (v.front() == '"' || v.front() == '\'')) v = v.substr(1, v.size() - 2);
      out[std::stoll(m[1])] = v;
    }
  }
  if (out.empty()) throw std::runtime_error(path.string() + ": no block " + block);
  return out;
}

void write_bytes(const fs::path& path, const void* data, size_t size) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

void write_text(const fs::path& path, const std::string& text) { write_bytes(path, text.data(), text.size()); }

void write_floats(const fs::path& path, const std::vector<float>& values) {
  write_bytes(path, values.data(), values.size() * sizeof(float));
}

namespace {

json read_json(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("cannot open " + p.string());
  return json::parse(in);
}

std::vector<double> flat(const json& rows, size_t nrows, size_t ncols) {
  std::vector<double> v;
  for (size_t r = 0; r < nrows; ++r)
    for (size_t c = 0; c < ncols; ++c) v.push_back(rows.at(r).at(c).get<double>());
  return v;
}

}  // namespace

data::KittiCalib kitti_calib_from_derived_json(const fs::path& json_path) {
  const json j = read_json(json_path);
  data::KittiCalib calib;
  calib.source = json_path.string();
  for (int cam = 0; cam < 4; ++cam)
    calib.entries["P" + std::to_string(cam)] = flat(j["cams"]["CAM" + std::to_string(cam)]["cam2img"], 3, 4);
  calib.entries["R0_rect"] = flat(j["R0_rect"], 3, 3);
  calib.entries["Tr_velo_to_cam"] = flat(j["Tr_velo_to_cam"], 3, 4);
  return calib;
}

std::array<double, 16> mat4_from_json_file(const fs::path& json_path, const std::vector<std::string>& keys) {
  json j = read_json(json_path);
  const json* node = &j;
  for (const auto& k : keys) node = &node->at(k);
  const auto v = flat(*node, 4, 4);
  std::array<double, 16> m{};
  std::copy(v.begin(), v.end(), m.begin());
  return m;
}

std::vector<data::Camera> nuscenes_demo_cameras(const fs::path& json_path, int64_t width, int64_t height) {
  const json j = read_json(json_path);
  std::vector<data::Camera> cams;
  for (const auto& [name, c] : j["cameras"].items()) {
    data::Camera cam;
    cam.name = name;
    cam.image_path = (json_path.parent_path() / c["img_path"].get<std::string>()).lexically_normal().string();
    cam.width = width;
    cam.height = height;
    const auto k = flat(c["cam2img"], 3, 3);
    std::copy(k.begin(), k.end(), cam.intrinsics.begin());
    const auto l = flat(c["lidar2cam"], 4, 4);
    std::copy(l.begin(), l.end(), cam.lidar_to_cam.begin());
    cams.push_back(cam);
  }
  return cams;
}

TinyNuScenes write_tiny_nuscenes(const fs::path& root) {
  TinyNuScenes t;
  t.root = root;
  t.lidarseg_ids = {17, 24, 0, 30};
  const fs::path tables = root / t.version;
  fs::create_directories(tables);
  const double s = std::sqrt(0.5);
  json sensor = json::array({{{"token", "sensor_lidar"}, {"channel", "LIDAR_TOP"}, {"modality", "lidar"}},
                             {{"token", "sensor_cam"}, {"channel", "CAM_FRONT"}, {"modality", "camera"}}});
  json calibrated = json::array(
      {{{"token", "cs_lidar"}, {"sensor_token", "sensor_lidar"}, {"translation", {1.0, 0.0, 1.8}},
        {"rotation", {s, 0.0, 0.0, -s}}, {"camera_intrinsic", json::array()}},
       {{"token", "cs_cam"}, {"sensor_token", "sensor_cam"}, {"translation", {1.5, 0.0, 1.5}},
        {"rotation", {0.5, -0.5, 0.5, -0.5}},
        {"camera_intrinsic", {{100.0, 0.0, 64.0}, {0.0, 100.0, 32.0}, {0.0, 0.0, 1.0}}}}});
  json ego = json::array(), samples = json::array(), sample_data = json::array(), lidarseg = json::array();
  for (int k = 0; k < 2; ++k) {
    const std::string sk = std::to_string(k);
    const int64_t t_lidar = 1000000 + 500000 * k, t_cam = t_lidar + 50000;
    const double x_lidar = 10.0 + 5.0 * k;
    ego.push_back({{"token", "ego_l" + sk}, {"translation", {x_lidar, 0.0, 0.0}}, {"rotation", {1.0, 0.0, 0.0, 0.0}},
                   {"timestamp", t_lidar}});
    ego.push_back({{"token", "ego_c" + sk}, {"translation", {x_lidar + 0.5, 0.0, 0.0}},
                   {"rotation", {1.0, 0.0, 0.0, 0.0}}, {"timestamp", t_cam}});
    const std::string sample = "sample" + sk, lidar = "sd_lidar" + sk;
    samples.push_back({{"token", sample}, {"timestamp", t_lidar}, {"scene_token", "scene0"},
                       {"prev", k == 0 ? "" : "sample0"}, {"next", k == 0 ? "sample1" : ""}});
    const std::string lidar_file = "samples/LIDAR_TOP/tiny__LIDAR_TOP__" + std::to_string(t_lidar) + ".pcd.bin";
    const std::string cam_file = "samples/CAM_FRONT/tiny__CAM_FRONT__" + std::to_string(t_cam) + ".png";
    sample_data.push_back({{"token", lidar}, {"sample_token", sample}, {"ego_pose_token", "ego_l" + sk},
                           {"calibrated_sensor_token", "cs_lidar"}, {"filename", lidar_file}, {"fileformat", "pcd"},
                           {"width", 0}, {"height", 0}, {"timestamp", t_lidar}, {"is_key_frame", true},
                           {"prev", ""}, {"next", ""}});
    sample_data.push_back({{"token", "sd_cam" + sk}, {"sample_token", sample}, {"ego_pose_token", "ego_c" + sk},
                           {"calibrated_sensor_token", "cs_cam"}, {"filename", cam_file}, {"fileformat", "png"},
                           {"width", 128}, {"height", 64}, {"timestamp", t_cam}, {"is_key_frame", true},
                           {"prev", ""}, {"next", ""}});
    const std::string seg_file = "lidarseg/" + t.version + "/" + lidar + "_lidarseg.bin";
    lidarseg.push_back({{"token", "seg" + sk}, {"sample_data_token", lidar}, {"filename", seg_file}});
    t.sample_tokens.push_back(sample);
    t.lidar_tokens.push_back(lidar);

    std::vector<float> pts;
    std::vector<uint8_t> seg;
    for (int64_t i = 0; i < t.points_per_scan; ++i) {
      const float x = i == 0 ? -2.0f : static_cast<float>(0.25 * i - 8.0);
      const float y = i == 0 ? 19.0f : static_cast<float>(5.0 + 0.1 * i);
      const float z = i == 0 ? -0.3f : -1.0f;
      pts.insert(pts.end(), {x, y, z, static_cast<float>(i), static_cast<float>(i % 32)});
      seg.push_back(t.lidarseg_ids[static_cast<size_t>(i) % t.lidarseg_ids.size()]);
    }
    write_floats(root / lidar_file, pts);
    write_bytes(root / seg_file, seg.data(), seg.size());
    at::Tensor img = at::zeros({64, 128, 3}, at::kByte);
    img.select(2, 0).fill_(200 + k);
    img.select(2, 2).fill_(7);
    fs::create_directories((root / cam_file).parent_path());
    data::write_image_png((root / cam_file).string(), img);
    at::Tensor mask = at::full({64, 128}, 24, at::kLong);  // driveable surface ...
    mask.slice(0, 0, 32).fill_(17);                         // ... under cars in the top half
    data::write_mask_png(data::mask_path_for_image((root / cam_file).string()), mask);
  }
  auto dump = [&](const char* name, const json& j) { write_text(tables / (std::string(name) + ".json"), j.dump(1)); };
  dump("sensor", sensor);
  dump("calibrated_sensor", calibrated);
  dump("ego_pose", ego);
  dump("sample", samples);
  dump("sample_data", sample_data);
  dump("lidarseg", lidarseg);
  dump("scene", json::array({{{"token", "scene0"}, {"name", "tiny"}, {"log_token", "log0"}, {"nbr_samples", 2},
                              {"first_sample_token", "sample0"}, {"last_sample_token", "sample1"}}}));
  dump("log", json::array({{{"token", "log0"}, {"logfile", "tiny"}, {"vehicle", "v"}, {"date_captured", "2026-12-12"},
                            {"location", "nowhere"}}}));
  dump("category", json::array({{{"token", "cat17"}, {"name", "vehicle.car"}, {"description", ""}, {"index", 17}},
                                {{"token", "cat24"}, {"name", "flat.driveable_surface"}, {"description", ""}, {"index", 24}}}));
  return t;
}

fs::path write_tiny_kitti(const fs::path& root) {
  const fs::path seq = root / "sequences" / "07";
  const uint32_t raw[5] = {40, 10, 0, 48, 50};
  for (int f = 0; f < 2; ++f) {
    char stem[16];
    std::snprintf(stem, sizeof(stem), "%06d", f);
    std::vector<float> pts;
    std::vector<uint32_t> labels;
    for (int i = 0; i < 10; ++i) {
      pts.insert(pts.end(), {5.0f + i, 0.5f * i - 2.0f, -1.0f + 0.1f * i, 0.01f * i});
      labels.push_back(raw[i % 5] | (3u << 16));
    }
    write_floats(seq / "velodyne" / (std::string(stem) + ".bin"), pts);
    write_bytes(seq / "labels" / (std::string(stem) + ".label"), labels.data(), labels.size() * 4);
    at::Tensor img = at::full({32, 64, 3}, 90 + f, at::kByte);
    const std::string img_path = (seq / "image_2" / (std::string(stem) + ".png")).string();
    fs::create_directories(seq / "image_2");
    data::write_image_png(img_path, img);
    at::Tensor mask = at::full({32, 64}, 40, at::kLong);
    mask.slice(1, 0, 10).fill_(10);
    data::write_mask_png(data::mask_path_for_image(img_path), mask);
  }
  // No final newline, as in the real odometry files.
  write_text(seq / "calib.txt",
             "P0: 100 0 32 0 0 100 16 0 0 0 1 0\n"
             "P1: 100 0 32 -50 0 100 16 0 0 0 1 0\n"
             "P2: 100 0 32 10 0 100 16 0 0 0 1 0\n"
             "P3: 100 0 32 -40 0 100 16 0 0 0 1 0\n"
             "Tr: 0 -1 0 0 0 0 -1 0 1 0 0 0");
  return root;
}

}  // namespace limoe::test

// Bad input (issue item 9): every kind fails with an exception naming the file and the problem.
#include <ATen/ATen.h>

#include <cmath>
#include <fstream>
#include <filesystem>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "limoe/data/image_io.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/label_map.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/nuscenes_tables.h"
#include "limoe/data/point_file.h"
#include "tests/limoe/data/reader_test_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;
using Catch::Contains;
using limoe::data::KittiDataset;
using limoe::data::KittiOptions;
using limoe::data::NuScenesDataset;
using limoe::data::NuScenesOptions;

namespace {

fs::path tiny_kitti(const std::string& name) { return limoe::test::write_tiny_kitti(limoe::test::scratch_dir(name)); }

KittiOptions kitti_options(const fs::path& root) {
  KittiOptions o;
  o.root = root.string();
  return o;
}

fs::path seq07(const fs::path& root) { return root / "sequences" / "07"; }

NuScenesOptions tiny_options(const limoe::test::TinyNuScenes& t) {
  NuScenesOptions o;
  o.root = t.root.string();
  o.cameras = {"CAM_FRONT"};
  return o;
}

// Replaces a table of the tiny nuScenes set with `text`.
void put_table(const limoe::test::TinyNuScenes& t, const std::string& table, const std::string& text) {
  limoe::test::write_text(t.root / t.version / (table + ".json"), text);
}

}  // namespace

TEST_CASE("bad input: truncated binary files name the file and the record size", "[data][errors]") {
  const auto dir = limoe::test::scratch_dir("bad_truncated");
  const fs::path bin = dir / "000000.bin";
  limoe::test::write_bytes(bin, "0123456789abcdefg", 17);
  CHECK_THROWS_WITH(limoe::data::read_kitti_scan(bin.string()),
                    Contains(bin.string()) && Contains("truncated") && Contains("not a multiple of 16"));
  const fs::path pcd = dir / "x.pcd.bin";
  limoe::test::write_bytes(pcd, "0123456789abcdefghijk", 21);
  CHECK_THROWS_WITH(limoe::data::read_nuscenes_pcd_bin(pcd.string()),
                    Contains(pcd.string()) && Contains("not a multiple of 20"));
  const fs::path label = dir / "000000.label";
  limoe::test::write_bytes(label, "012345", 6);
  CHECK_THROWS_WITH(limoe::data::read_semantic_kitti_labels(label.string(), -1),
                    Contains(label.string()) && Contains("not a multiple of 4"));

  // Through the dataset: a scan cut short in a KITTI layout.
  const auto root = tiny_kitti("bad_truncated_kitti");
  const fs::path scan = seq07(root) / "velodyne" / "000001.bin";
  fs::resize_file(scan, 10 * 16 - 3);
  KittiDataset ds(kitti_options(root));
  CHECK_NOTHROW(ds.get(0));
  CHECK_THROWS_WITH(ds.get(1), Contains(scan.string()) && Contains("157 bytes"));
}

TEST_CASE("bad input: label count != point count", "[data][errors]") {
  const auto root = tiny_kitti("bad_label_count");
  const fs::path label = seq07(root) / "labels" / "000000.label";
  fs::resize_file(label, 9 * 4);
  CHECK_THROWS_WITH(KittiDataset(kitti_options(root)).get(0),
                    Contains(label.string()) && Contains("label count 9 != point count 10"));

  const auto tiny = limoe::test::write_tiny_nuscenes(limoe::test::scratch_dir("bad_lidarseg_count"));
  const fs::path seg = tiny.root / "lidarseg" / tiny.version / (tiny.lidar_tokens[1] + "_lidarseg.bin");
  fs::resize_file(seg, 65);
  NuScenesDataset ds(tiny_options(tiny));
  CHECK_NOTHROW(ds.get(0));
  CHECK_THROWS_WITH(ds.get(1), Contains(seg.string()) && Contains("label count 65 != point count 64"));
}

TEST_CASE("bad input: NaN and infinite point values", "[data][errors]") {
  const auto dir = limoe::test::scratch_dir("bad_nan");
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const fs::path bin = dir / "000000.bin";
  limoe::test::write_floats(bin, {1, 2, 3, 0.5f, 4, 5, 6, 0.5f, 7, nan, 9, 0.5f});
  CHECK_THROWS_WITH(limoe::data::read_kitti_scan(bin.string()),
                    Contains(bin.string()) && Contains("point 2 field 1 is NaN"));
  const fs::path pcd = dir / "x.pcd.bin";
  limoe::test::write_floats(pcd, {1, 2, 3, 10, 0, 4, 5, -inf, 10, 1});
  CHECK_THROWS_WITH(limoe::data::read_nuscenes_pcd_bin(pcd.string()),
                    Contains(pcd.string()) && Contains("point 1 field 2 is infinite"));
  const fs::path ring = dir / "ring.pcd.bin";
  limoe::test::write_floats(ring, {1, 2, 3, 10, 0.5f});
  CHECK_THROWS_WITH(limoe::data::read_nuscenes_pcd_bin(ring.string()),
                    Contains(ring.string()) && Contains("ring") && Contains("non-negative integer"));
}

TEST_CASE("bad input: coordinates beyond any LiDAR's range refuse the file", "[data][errors][reliability]") {
  const auto dir = limoe::test::scratch_dir("bad_far");
  const fs::path bin = dir / "000000.bin";
  // |x| = 1e6 m at point 1, FLT_MAX at point 2: the first one is named.
  limoe::test::write_floats(bin, {1, 2, 3, 0.5f, 1e6f, 5, 6, 1e30f, 3.4e38f, 0, 0, 0.5f});
  CHECK_THROWS_WITH(limoe::data::read_kitti_scan(bin.string()),
                    Contains(bin.string()) && Contains("point 1 has x = 1e+06") && Contains("<= 10000 m"));
  const fs::path pcd = dir / "x.pcd.bin";
  limoe::test::write_floats(pcd, {1, 2, -20000, 10, 0});
  CHECK_THROWS_WITH(limoe::data::read_nuscenes_pcd_bin(pcd.string()),
                    Contains(pcd.string()) && Contains("point 0 has z = -20000"));
  // The limit itself and large non-coordinate fields (intensity 1e30 above) are accepted.
  const fs::path edge = dir / "000001.bin";
  limoe::test::write_floats(edge, {1e4f, -1e4f, 0, 1e30f});
  CHECK(limoe::data::read_kitti_scan(edge.string()).points.size(0) == 1);
}

TEST_CASE("bad input: a camera image larger than any camera is refused before decoding", "[data][errors][reliability]") {
  const auto dir = limoe::test::scratch_dir("bad_huge_image");
  // A PNG signature and IHDR chunk claiming 20000 x 10 pixels; nothing decodable after it.
  std::string png("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR", 16);
  const unsigned char size[8] = {0, 0, 0x4e, 0x20, 0, 0, 0, 10};
  png.append(reinterpret_cast<const char*>(size), 8);
  png.append(64, '\0');
  const fs::path wide = dir / "wide.png";
  limoe::test::write_bytes(wide, png.data(), png.size());
  CHECK_THROWS_WITH(limoe::data::read_image_rgb(wide.string()),
                    Contains(wide.string()) && Contains("is 20000 x 10 pixels; expected 1 to 8192 per side"));
  // The size probe (inspect, and datasets read without pixels) refuses it too.
  CHECK_THROWS_WITH(limoe::data::read_image_size(wide.string()), Contains(wide.string()) && Contains("is 20000 x 10 pixels"));
  // 8192 x 8 is allowed by the bound: the same bytes then fail later (cut off: no IEND chunk), naming the file.
  const unsigned char edge[8] = {0, 0, 0x20, 0, 0, 0, 0, 8};
  std::string ok = png.substr(0, 16);
  ok.append(reinterpret_cast<const char*>(edge), 8);
  ok.append(64, '\0');
  const fs::path at_bound = dir / "edge.png";
  limoe::test::write_bytes(at_bound, ok.data(), ok.size());
  CHECK_THROWS_WITH(limoe::data::read_image_rgb(at_bound.string()), Contains(at_bound.string()) && Contains("truncated"));
}

// issue 18: a cut-off camera JPEG was decoded without a word (libjpeg greys out the missing rows
// and only warns on stderr), and `inspect` read its size from the intact header.
TEST_CASE("bad input: a cut-off camera JPEG or PNG is refused naming the file", "[data][errors][reliability]") {
  const auto dir = limoe::test::scratch_dir("bad_cut_image");
  cv::Mat img(48, 64, CV_8UC3);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  for (const std::string ext : {".jpg", ".png"}) {
    std::vector<uint8_t> whole;
    REQUIRE(cv::imencode(ext, img, whole));
    const fs::path full = dir / ("full" + ext), cut = dir / ("cut" + ext), padded = dir / ("padded" + ext);
    limoe::test::write_bytes(full, whole.data(), whole.size());
    limoe::test::write_bytes(cut, whole.data(), whole.size() * 2 / 3);
    std::vector<uint8_t> pad = whole;
    pad.resize(whole.size() + 100, 0);  // bytes after the end marker, as some cameras write
    limoe::test::write_bytes(padded, pad.data(), pad.size());
    INFO(ext);
    CHECK(limoe::data::read_image_rgb(full.string()).size(0) == 48);
    CHECK(limoe::data::read_image_rgb(padded.string()).size(1) == 64);
    CHECK(limoe::data::read_image_size(full.string()).width == 64);
    const std::string marker = ext == ".jpg" ? "JPEG end-of-image marker" : "PNG IEND chunk";
    CHECK_THROWS_WITH(limoe::data::read_image_rgb(cut.string()),
                      Contains(cut.string()) && Contains("is truncated") && Contains(marker));
    CHECK_THROWS_WITH(limoe::data::read_image_size(cut.string()), Contains(cut.string()) && Contains("is truncated"));
  }
}

TEST_CASE("bad input: missing or broken calibration and camera files", "[data][errors]") {
  {
    const auto root = tiny_kitti("bad_calib_missing");
    const fs::path calib = seq07(root) / "calib.txt";
    fs::remove(calib);
    CHECK_THROWS_WITH(KittiDataset(kitti_options(root)), Contains(calib.string()) && Contains("not found"));
    auto o = kitti_options(root);
    o.cameras = {};
    CHECK_NOTHROW(KittiDataset(o));  // no cameras, no calibration needed
  }
  {
    const auto root = tiny_kitti("bad_calib_content");
    const fs::path calib = seq07(root) / "calib.txt";
    limoe::test::write_text(calib, "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nP2: 1 0 0 0 0 1 0 0 0 0 1\nTr: 1 0 0 0 0 1 0 0 0 0 1 0\n");
    CHECK_THROWS_WITH(limoe::data::read_kitti_calib(calib.string()),
                      Contains(calib.string() + ":2") && Contains("'P2' has 11 values, expected 12"));
    limoe::test::write_text(calib, "P2: 1 0 0 0 0 1 0 0 0 0 1 x0\n");
    CHECK_THROWS_WITH(limoe::data::read_kitti_calib(calib.string()), Contains(calib.string() + ":1") && Contains("bad number 'x0'"));
    limoe::test::write_text(calib, "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nTr: 1 0 0 0 0 1 0 0 0 0 1 0");
    CHECK_THROWS_WITH(KittiDataset(kitti_options(root)), Contains(calib.string()) && Contains("no 'P2' entry"));
    limoe::test::write_text(calib, "P2 1 0 0\n");
    CHECK_THROWS_WITH(limoe::data::read_kitti_calib(calib.string()), Contains("expected 'KEY: values'"));
  }
  {
    const auto root = tiny_kitti("bad_camera_file");
    const fs::path image = seq07(root) / "image_2" / "000001.png";
    fs::remove(image);
    KittiDataset ds(kitti_options(root));
    CHECK_THROWS_WITH(ds.get(1), Contains(image.string()) && Contains("not found"));
    auto o = kitti_options(root);
    o.load_images = false;
    CHECK_THROWS_WITH(KittiDataset(o).get(1), Contains(image.string()) && Contains("not found"));
    // A corrupt image and a colour mask are different problems with their own messages.
    const fs::path other = seq07(root) / "image_2" / "000000.png";
    limoe::test::write_text(other, "this is not a png");
    CHECK_THROWS_WITH(ds.get(0), Contains(other.string()) && Contains("cannot decode"));
    CHECK_THROWS_WITH(limoe::data::read_mask_png(other.string()), Contains(other.string()) && Contains("cannot decode"));
    const fs::path colour = seq07(root) / "colour.png";
    limoe::data::write_image_png(colour.string(), at::zeros({4, 4, 3}, at::kByte));
    CHECK_THROWS_WITH(limoe::data::read_mask_png(colour.string()), Contains(colour.string()) && Contains("single-channel"));
  }
  {
    const auto tiny = limoe::test::write_tiny_nuscenes(limoe::test::scratch_dir("bad_nuscenes_camera"));
    NuScenesOptions all = tiny_options(tiny);
    all.cameras = NuScenesOptions{}.cameras;  // six cameras, the set has one
    CHECK_THROWS_WITH(NuScenesDataset(all), Contains("sample0") && Contains("no key-frame sample_data for channel CAM_FRONT_RIGHT"));
    const fs::path image = tiny.root / "samples" / "CAM_FRONT" / "tiny__CAM_FRONT__1550000.png";
    fs::remove(image);
    NuScenesDataset ds(tiny_options(tiny));
    CHECK_NOTHROW(ds.get(0));
    CHECK_THROWS_WITH(ds.get(1), Contains(image.string()) && Contains("not found"));
    // Image size disagreeing with sample_data.
    limoe::data::write_image_png(image.string(), at::zeros({10, 10, 3}, at::kByte));
    CHECK_THROWS_WITH(ds.get(1), Contains(image.string()) && Contains("10x10") && Contains("128x64"));
  }
}

TEST_CASE("bad input: malformed JSON tables", "[data][errors]") {
  const auto tiny = limoe::test::write_tiny_nuscenes(limoe::test::scratch_dir("bad_json"));
  const auto o = tiny_options(tiny);
  const std::string dir = (tiny.root / tiny.version).string();
  REQUIRE_NOTHROW(NuScenesDataset(o));
  // Each broken table is put back afterwards, so every check sees exactly one problem.
  auto check = [&](const std::string& table, const std::string& text, const std::string& problem) {
    INFO(table << ": " << text);
    const fs::path file = tiny.root / tiny.version / (table + ".json");
    std::ifstream in(file);
    const std::string original((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    in.close();
    put_table(tiny, table, text);
    CHECK_THROWS_WITH(NuScenesDataset(o), Contains(file.string()) && Contains(problem));
    put_table(tiny, table, original);
  };
  check("sample", R"([{"token": "sample0", "timestamp": 1,)", "malformed JSON");
  check("sample", R"({"token": "sample0"})", "expected a JSON array of records");
  check("sample", R"([{"timestamp": 1, "scene_token": "scene0"}])", "record 0: missing field 'token'");
  check("sample", R"([{"token": 5, "timestamp": 1, "scene_token": "scene0"}])", "field 'token' must be a string");
  check("sample", R"([{"token": "sample0", "timestamp": "soon", "scene_token": "scene0"}])", "field 'timestamp' must be a number");
  check("sample", R"([{"token": "a", "timestamp": 1, "scene_token": "scene0"}, {"token": "a", "timestamp": 2, "scene_token": "scene0"}])",
        "record 1 (token a): duplicate token");
  check("sample", R"([{"token": "sample0", "timestamp": 1, "scene_token": "nope"}])", "scene_token 'nope' not found");
  check("sample_data", R"([{"token": "x", "sample_token": "ghost", "ego_pose_token": "ego_l0", "calibrated_sensor_token": "cs_lidar",
        "filename": "f", "timestamp": 1, "is_key_frame": true}])", "sample_token 'ghost' not found");
  check("sample_data", R"([{"token": "x", "sample_token": "sample0", "ego_pose_token": "ego_l0", "calibrated_sensor_token": "cs_lidar",
        "filename": "f", "timestamp": 1, "is_key_frame": "yes"}])", "'is_key_frame' must be true or false");
  check("ego_pose", R"([{"token": "ego_l0", "translation": [1, 2], "rotation": [1, 0, 0, 0], "timestamp": 1}])",
        "field 'translation' must be an array of 3 numbers");
  check("ego_pose", R"([{"token": "ego_l0", "translation": [1, 2, 3], "rotation": [2, 0, 0, 0], "timestamp": 1}])", "has norm 2");
  check("calibrated_sensor", R"([{"token": "cs_lidar", "sensor_token": "ghost", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0]}])",
        "sensor_token 'ghost' not found");
  check("calibrated_sensor", R"([{"token": "c", "sensor_token": "sensor_cam", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0],
        "camera_intrinsic": [[1, 0], [0, 1]]}])", "camera_intrinsic must be [] or a 3x3 array");
  // issue 18: a zero intrinsic matrix was accepted (every point projected to NaN without a word).
  check("calibrated_sensor", R"([{"token": "c", "sensor_token": "sensor_cam", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0],
        "camera_intrinsic": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}])", "camera_intrinsic is not a camera matrix");
  check("calibrated_sensor", R"([{"token": "c", "sensor_token": "sensor_cam", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0],
        "camera_intrinsic": [[100, 0, 64], [0, -100, 32], [0, 0, 1]]}])", "fy -100.000000");
  check("lidarseg", R"([{"token": "s", "sample_data_token": "ghost", "filename": "f"}])", "sample_data_token 'ghost' not found");
  check("category", R"([{"token": "a", "name": "x", "index": 3}, {"token": "b", "name": "y", "index": 3}])", "index 3 appears twice");
  REQUIRE_NOTHROW(NuScenesDataset(o));
  fs::remove(tiny.root / tiny.version / "sensor.json");
  CHECK_THROWS_WITH(NuScenesDataset(o), Contains(dir + "/sensor.json") && Contains("table 'sensor' not found"));
}

TEST_CASE("bad input: unknown raw label ids", "[data][errors]") {
  const auto root = tiny_kitti("bad_unknown_label");
  const fs::path label = seq07(root) / "labels" / "000001.label";
  std::vector<uint32_t> raw(10, 40);
  raw[6] = 7 | (5u << 16);  // 7 is no SemanticKITTI class; the instance bits must not hide that
  limoe::test::write_bytes(label, raw.data(), raw.size() * 4);
  KittiDataset ds(kitti_options(root));
  CHECK_NOTHROW(ds.get(0));
  CHECK_THROWS_WITH(ds.get(1), Contains(label.string()) && Contains("unknown raw label id 7") && Contains("index 6"));

  const fs::path mask = seq07(root) / "image_2" / "000000.mask.png";
  limoe::data::write_mask_png(mask.string(), at::full({32, 64}, 300, at::kLong));  // 16-bit, unknown id
  CHECK_THROWS_WITH(ds.get(0), Contains(mask.string()) && Contains("unknown raw label id 300"));

  const auto tiny = limoe::test::write_tiny_nuscenes(limoe::test::scratch_dir("bad_unknown_lidarseg"));
  const fs::path seg = tiny.root / "lidarseg" / tiny.version / (tiny.lidar_tokens[0] + "_lidarseg.bin");
  std::vector<uint8_t> ids(64, 24);
  ids[10] = 40;  // nuScenes-lidarseg has 32 categories
  limoe::test::write_bytes(seg, ids.data(), ids.size());
  CHECK_THROWS_WITH(NuScenesDataset(tiny_options(tiny)).get(0),
                    Contains(seg.string()) && Contains("unknown raw label id 40") && Contains("nuscenes"));
}

TEST_CASE("bad input: missing folders and files of a layout", "[data][errors]") {
  const auto root = tiny_kitti("bad_missing_folders");
  auto o = kitti_options(root);
  o.root = (root / "nowhere").string();
  CHECK_THROWS_WITH(KittiDataset(o), Contains(o.root) && Contains("folder not found"));
  o.root = seq07(root).string();  // one level too deep: no sequences/ inside
  CHECK_THROWS_WITH(KittiDataset(o), Contains(o.root + "/sequences") && Contains("folder not found"));
  o = kitti_options(root);
  o.sequences = {"05"};
  CHECK_THROWS_WITH(KittiDataset(o), Contains((root / "sequences" / "05").string()) && Contains("sequence folder not found"));
  o = kitti_options(root);
  o.label_dir = "labels_v2";
  CHECK_THROWS_WITH(KittiDataset(o), Contains((seq07(root) / "labels_v2").string()) && Contains("label folder not found"));
  o = kitti_options(root);
  o.cameras = {"image_3"};
  CHECK_THROWS_WITH(KittiDataset(o), Contains((seq07(root) / "image_3").string()) && Contains("folder not found"));
  o.cameras = {"cam_left"};
  CHECK_THROWS_WITH(KittiDataset(o), Contains("cam_left") && Contains("image_0 .. image_3"));
  o = kitti_options(root);
  o.label_map = "no_such_map";
  CHECK_THROWS_WITH(KittiDataset(o), Contains("label map 'no_such_map' not found"));
  fs::remove(seq07(root) / "labels" / "000001.label");
  CHECK_THROWS_WITH(KittiDataset(kitti_options(root)),
                    Contains((seq07(root) / "labels" / "000001.label").string()) && Contains("not found"));
  fs::remove_all(seq07(root) / "velodyne");
  CHECK_THROWS_WITH(KittiDataset(kitti_options(root)), Contains((seq07(root) / "velodyne").string()) && Contains("velodyne folder not found"));
  fs::create_directories(seq07(root) / "velodyne");
  o = kitti_options(root);
  o.load_labels = false;
  o.cameras = {};
  CHECK_THROWS_WITH(KittiDataset(o), Contains("no .bin scans found"));

  const auto tiny = limoe::test::write_tiny_nuscenes(limoe::test::scratch_dir("bad_missing_nuscenes"));
  auto n = tiny_options(tiny);
  n.version = "v1.0-trainval";
  CHECK_THROWS_WITH(NuScenesDataset(n), Contains((tiny.root / "v1.0-trainval").string()) && Contains("folder not found"));
  n = tiny_options(tiny);
  const fs::path lidar = tiny.root / "samples" / "LIDAR_TOP" / "tiny__LIDAR_TOP__1000000.pcd.bin";
  fs::remove(lidar);
  CHECK_THROWS_WITH(NuScenesDataset(n).get(0), Contains(lidar.string()) && Contains("not found"));
  fs::remove(tiny.root / "lidarseg" / tiny.version / (tiny.lidar_tokens[1] + "_lidarseg.bin"));
  CHECK_THROWS_WITH(NuScenesDataset(n).get(1), Contains(tiny.lidar_tokens[1] + "_lidarseg.bin") && Contains("not found"));
}

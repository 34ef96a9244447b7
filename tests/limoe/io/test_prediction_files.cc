// Prediction files: the label map inverse against semantic-kitti-api's learning_map_inv and the
// nuScenes category indices, .label files read back through the KITTI reader, PLY header and body.
#include <ATen/ATen.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "limoe/data/kitti_reader.h"
#include "limoe/data/label_map.h"
#include "limoe/data/point_file.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/prediction_files.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;

TEST_CASE("inverse_label_map reproduces learning_map_inv and the nuScenes category indices", "[io][eval]") {
  // docs/formats.md §1.3 learning_map_inv 1..19 (mmdet3d ids 0..18), then ignore -> 0 "unlabeled".
  const std::vector<int64_t> kitti = {10, 11, 15, 18, 20, 30, 31, 32, 40, 44, 48, 49, 50, 51, 70, 71, 72, 80, 81, 0};
  CHECK(limoe::io::inverse_label_map(limoe::data::LabelMap::load("semantickitti")) == kitti);
  // docs/formats.md §2.4: a category index of every class (the named one where a name matches).
  const std::vector<int64_t> nus = {9, 14, 15, 17, 18, 21, 2, 12, 22, 23, 24, 25, 26, 27, 28, 30, 0};
  CHECK(limoe::io::inverse_label_map(limoe::data::LabelMap::load("nuscenes")) == nus);
  // Every inverse maps back to its class.
  for (const char* name : {"semantickitti", "nuscenes", "synthetic"}) {
    const auto lm = limoe::data::LabelMap::load(name);
    const auto inv = limoe::io::inverse_label_map(lm);
    for (int64_t c = 0; c <= lm.num_classes(); ++c) CHECK(lm.raw_to_train.at(inv[static_cast<size_t>(c)]) == c);
  }
}

TEST_CASE(".label predictions read back through the KITTI reader give the same train ids", "[io][eval]") {
  const auto lm = limoe::data::LabelMap::load("semantickitti");
  const auto inv = limoe::io::inverse_label_map(lm);
  const fs::path src = limoe::test::fixture("squeezesegv3/sample_data/sequences/00/velodyne");
  // Ground truth of the real scan as "predictions": raw -> train -> inverse -> .label -> reader.
  const at::Tensor raw = limoe::data::read_semantic_kitti_labels((src / "000000.label").string(), 124668);
  const at::Tensor train = lm.map(raw, "fixture");
  const fs::path root = limoe::test::scratch_dir("label_round_trip");
  const fs::path seq = root / "sequences" / "00";
  fs::create_directories(seq / "velodyne");
  fs::copy_file(src / "000000.bin", seq / "velodyne" / "000000.bin");
  limoe::io::write_kitti_label_file((seq / "labels" / "000000.label").string(), train, inv);
  CHECK(fs::file_size(seq / "labels" / "000000.label") == 124668u * 4u);
  limoe::data::KittiOptions o;
  o.root = root.string();
  o.cameras = {};
  o.load_images = false;
  const limoe::data::KittiDataset ds(o);
  REQUIRE(ds.size() == 1);
  const auto scan = ds.get(0);
  REQUIRE(scan.has_labels());
  CHECK(at::equal(scan.labels, train));
  // The raw values themselves: the upper 16 bits are 0, moving-motorcyclist (255) became 32.
  const std::string bytes = limoe::io::read_file((seq / "labels" / "000000.label").string());
  std::vector<uint32_t> v(124668);
  std::memcpy(v.data(), bytes.data(), bytes.size());
  const int64_t* r = raw.data_ptr<int64_t>();
  int64_t moving = 0;
  for (size_t i = 0; i < v.size(); ++i) {
    if (r[i] == 255) {
      CHECK(v[i] == 32u);
      ++moving;
    }
    if (r[i] == 40) CHECK(v[i] == 40u);
  }
  CHECK(moving == 88);  // docs/fixtures.md: 255:88
  // Bad ids name the file.
  CHECK_THROWS_WITH(limoe::io::write_kitti_label_file((root / "bad.label").string(), at::tensor({0, 25}, at::kLong), inv),
                    Catch::Contains("bad.label") && Catch::Contains("25"));
}

TEST_CASE("PLY: binary little-endian header, vertex count and the records", "[io][eval]") {
  const at::Tensor pts = at::tensor({1.5f, -2.0f, 0.25f, 7.0f, 3.0f, 4.0f, 5.0f, 0.0f, -1.0f, 0.0f, 1.0f, 2.0f}).view({3, 4});
  const at::Tensor rgb = at::tensor({255, 0, 0, 0, 128, 0, 1, 2, 3}, at::kByte).view({3, 3});
  const fs::path path = limoe::test::scratch_dir("ply") / "cloud.ply";
  limoe::io::write_ply(path.string(), pts, rgb);
  const std::string s = limoe::io::read_file(path.string());
  const std::string end = "end_header\n";
  const size_t body = s.find(end);
  REQUIRE(body != std::string::npos);
  const std::string header = s.substr(0, body + end.size());
  CHECK(header.rfind("ply\nformat binary_little_endian 1.0\n", 0) == 0);
  CHECK(header.find("element vertex 3\n") != std::string::npos);
  CHECK(header.find("property float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
                    "property uchar blue\n") != std::string::npos);
  REQUIRE(s.size() == header.size() + 3 * 15);
  for (int i = 0; i < 3; ++i) {
    float xyz[3];
    std::memcpy(xyz, s.data() + header.size() + 15 * i, 12);
    for (int k = 0; k < 3; ++k) CHECK(xyz[k] == pts[i][k].item<float>());
    for (int k = 0; k < 3; ++k)
      CHECK(static_cast<uint8_t>(s[header.size() + 15 * i + 12 + k]) == rgb[i][k].item<uint8_t>());
  }
  CHECK_THROWS_WITH(limoe::io::write_ply(path.string(), pts, rgb.slice(0, 0, 2)), Catch::Contains("cloud.ply"));
}

// SemanticKITTI-layout reader on the real fixtures (counts from docs/fixtures.md) and on a
// small layout written here; calibration, projection into image_2, palette PNGs, ring recovery.
#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "limoe/data/image_io.h"
#include "limoe/data/kitti_calib.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/data/ring_recovery.h"
#include "limoe/geometry/camera_projection.h"
#include "tests/limoe/data/reader_test_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;
using limoe::data::Camera;
using limoe::data::KittiCalib;
using limoe::data::KittiDataset;
using limoe::data::KittiOptions;
using limoe::test::fixture;
using limoe::test::id_histogram;
using Hist = std::map<int64_t, int64_t>;

namespace {

// K · lidar_to_cam (3x4) by plain loops, to compare with a P·T written out by hand.
std::array<double, 12> k_times_t(const std::array<double, 9>& k, const std::array<double, 16>& t) {
  std::array<double, 12> out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c)
      for (int i = 0; i < 3; ++i) out[r * 4 + c] += k[r * 3 + i] * t[i * 4 + c];
  return out;
}

Camera camera_from(const KittiCalib& calib, int cam, int64_t w, int64_t h) {
  Camera c;
  c.name = "image_" + std::to_string(cam);
  c.intrinsics = calib.intrinsics(cam);
  c.lidar_to_cam = calib.lidar_to_cam(cam);
  c.width = w;
  c.height = h;
  return c;
}

}  // namespace

TEST_CASE("SemanticKITTI seq 00 with labels beside the scans reads with the MANIFEST counts", "[data][kitti][fixture]") {
  KittiOptions o;
  o.root = fixture("squeezesegv3/sample_data").string();
  o.label_dir = "velodyne";
  o.cameras = {};
  KittiDataset ds(o);
  REQUIRE(ds.size() == 3);
  CHECK(ds.id(0) == "00/000000");
  CHECK(ds.id(2) == "00/000002");
  const int64_t counts[3] = {124668, 124605, 124478};
  for (size_t i = 0; i < 3; ++i) {
    const auto s = ds.get(i);
    CHECK(s.num_points() == counts[i]);
    CHECK(s.labels.size(0) == counts[i]);
    CHECK(s.cameras.empty());
  }
  const auto s = ds.get(0);
  CHECK(s.points[0][0].item<float>() == Approx(52.898).margin(1e-3));
  CHECK(s.points[0][1].item<float>() == Approx(0.0230).margin(1e-4));
  CHECK(s.points[0][2].item<float>() == Approx(1.998).margin(1e-3));
  CHECK(s.points[0][3].item<float>() == Approx(0.08).margin(1e-3));
  CHECK(s.points.select(1, 0).min().item<float>() == Approx(-78.09).margin(0.01));
  CHECK(s.points.select(1, 0).max().item<float>() == Approx(77.97).margin(0.01));
  CHECK(s.points.select(1, 3).max().item<float>() == Approx(0.99).margin(0.005));
  // docs/fixtures.md §1.1 histogram after learning_map {0:4886, 1:4234, 8:88, ...}, shifted to the mmdet3d ids.
  const Hist want{{19, 4886}, {0, 4234}, {7, 88},   {8, 35281}, {9, 3268},  {10, 26360}, {12, 18268},
                  {13, 370},  {14, 27123}, {15, 1192}, {16, 2964}, {17, 532}, {18, 102}};
  CHECK(id_histogram(s.labels) == want);
  const Hist raw_want{{0, 2184},  {1, 4},     {10, 4234}, {40, 34228}, {44, 3268}, {48, 26360},
                      {50, 18268}, {51, 370},  {52, 1471}, {60, 1053},  {70, 27123}, {71, 1192},
                      {72, 2964}, {80, 532},  {81, 102},  {99, 1227},  {255, 88}};
  const auto raw = limoe::data::read_semantic_kitti_labels(
      fixture("squeezesegv3/sample_data/sequences/00/velodyne/000000.label").string(), 124668);
  CHECK(id_histogram(raw) == raw_want);
  const auto raw1 = limoe::data::read_semantic_kitti_labels(
      fixture("squeezesegv3/sample_data/sequences/00/velodyne/000001.label").string(), -1);
  CHECK(id_histogram(raw1)[255] == 73);
}

TEST_CASE("the 50-point SemanticKITTI subset reads with its MANIFEST histogram", "[data][kitti][fixture]") {
  KittiOptions o;
  o.root = fixture("mmdet3d/tests/data/semantickitti").string();
  o.cameras = {};
  KittiDataset ds(o);
  REQUIRE(ds.size() == 1);
  const auto s = ds.get(0);
  CHECK(s.num_points() == 50);
  CHECK(s.points.select(1, 0).min().item<float>() == Approx(-52.9).margin(0.05));
  CHECK(s.points.select(1, 0).max().item<float>() == Approx(72.7).margin(0.05));
  // raw {0:2, 50:25, 52:1, 70:17, 71:3, 80:2} -> 0 and 52 ignored (19), building 12, vegetation 14, trunk 15, pole 17
  CHECK(id_histogram(s.labels) == Hist{{19, 3}, {12, 25}, {14, 17}, {15, 3}, {17, 2}});
}

TEST_CASE("odometry calib.txt without a final newline gives K·lidar_to_cam = P2·Tr", "[data][kitti][calib][fixture]") {
  const auto path = fixture("monoscene/calib.txt");
  {
    std::ifstream in(path, std::ios::binary);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    REQUIRE(!text.empty());
    REQUIRE(text.back() != '\n');  // the case this test is for
  }
  const KittiCalib calib = limoe::data::read_kitti_calib(path.string());
  REQUIRE(calib.entries.size() == 5);
  for (const char* key : {"P0", "P1", "P2", "P3", "Tr"}) CHECK(calib.at(key).size() == 12);
  const auto& p2 = calib.at("P2");
  CHECK(p2[0] == Approx(718.856));
  CHECK(p2[5] == Approx(718.856));
  CHECK(p2[2] == Approx(607.1928));
  CHECK(p2[6] == Approx(185.2157));
  CHECK(p2[3] == Approx(45.38225));
  CHECK(-calib.at("P1")[3] / calib.at("P1")[0] == Approx(0.5372).margin(1e-4));  // stereo baseline
  CHECK(calib.at("Tr")[0] == Approx(4.276802385584e-04));
  for (int cam : {2, 3}) {
    const auto& p = calib.at("P" + std::to_string(cam));
    const auto& tr = calib.at("Tr");
    std::array<double, 12> want{};  // P (3x4) · [Tr; 0 0 0 1] written out
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        for (int i = 0; i < 3; ++i) want[r * 4 + c] += p[r * 4 + i] * tr[i * 4 + c];
        if (c == 3) want[r * 4 + c] += p[r * 4 + 3];
      }
    const auto got = k_times_t(calib.intrinsics(cam), calib.lidar_to_cam(cam));
    for (int i = 0; i < 12; ++i) CHECK(got[i] == Approx(want[i]).margin(1e-9));
    const auto t = calib.lidar_to_cam(cam);
    CHECK(t[12] == 0.0);
    CHECK(t[15] == 1.0);
  }
  CHECK(limoe::data::kitti_camera_index("image_3") == 3);
}

TEST_CASE("seq 00 frame 0 projects 19 369 points into a 1241x376 image_2", "[data][kitti][projection][fixture]") {
  const KittiCalib calib = limoe::data::read_kitti_calib(fixture("monoscene/calib.txt").string());
  const auto scan = limoe::data::read_kitti_scan(fixture("squeezesegv3/sample_data/sequences/00/velodyne/000000.bin").string());
  const auto raw = limoe::data::read_semantic_kitti_labels(
      fixture("squeezesegv3/sample_data/sequences/00/velodyne/000000.label").string(), scan.num_points());
  const auto pairs = limoe::geometry::project_to_camera(scan.points, camera_from(calib, 2, 1241, 376), 0.0, 0.0);
  CHECK(pairs.size() == 19369);
  // Road (raw 40) lands low in the image and buildings (50) higher up (docs/fixtures.md: v ≈ 299 and ≈ 173).
  const at::Tensor cls = raw.index_select(0, pairs.point_index);
  CHECK(pairs.v.index({cls == 40}).mean().item<double>() == Approx(299).margin(3));
  CHECK(pairs.v.index({cls == 50}).mean().item<double>() == Approx(173).margin(3));
}

TEST_CASE("KITTI object 000008 projects all 17 238 points into its 1242x375 image_2", "[data][kitti][projection][fixture]") {
  const auto json = fixture("mmdet3d/derived/kitti_demo_000008_calib.json");
  KittiCalib calib = limoe::test::kitti_calib_from_derived_json(json);
  // 000008.txt holds the same P2 as a 4x4 (16 floats).
  std::ifstream txt(fixture("mmdet3d/demo/data/kitti/000008.txt"));
  std::vector<double> p2_4x4((std::istream_iterator<double>(txt)), std::istream_iterator<double>());
  REQUIRE(p2_4x4.size() == 16);
  for (int i = 0; i < 12; ++i) CHECK(p2_4x4[i] == Approx(calib.at("P2")[i]));
  calib.entries["P2"].assign(p2_4x4.begin(), p2_4x4.begin() + 12);

  // The same calibration written as a KITTI object calib file must read back to the same chain.
  const auto dir = limoe::test::scratch_dir("kitti_object_calib");
  std::string text;
  for (const char* key : {"P0", "P1", "P2", "P3", "R0_rect", "Tr_velo_to_cam"}) {
    text += std::string(key) + ":";
    char buf[64];
    for (double v : calib.at(key)) { std::snprintf(buf, sizeof(buf), " %.17g", v); text += buf; }
    text += "\n";
  }
  limoe::test::write_text(dir / "000008.txt", text);
  const KittiCalib read = limoe::data::read_kitti_calib((dir / "000008.txt").string());
  CHECK(read.lidar_to_cam(2) == calib.lidar_to_cam(2));

  // K · lidar_to_cam equals mmdet3d's lidar2img = P2 · R0_rect · Tr_velo_to_cam (docs/fixtures.md: atol 1e-4).
  const auto lidar2img = limoe::test::mat4_from_json_file(json, {"cams", "CAM2", "lidar2img"});
  const auto kt = k_times_t(read.intrinsics(2), read.lidar_to_cam(2));
  for (int i = 0; i < 12; ++i) CHECK(kt[i] == Approx(lidar2img[i]).margin(1e-4));

  const at::Tensor image = limoe::data::read_image_rgb(fixture("mmdet3d/demo/data/kitti/000008.png").string());
  REQUIRE(image.sizes() == at::IntArrayRef({375, 1242, 3}));
  const auto sums = image.to(at::kLong).sum(at::IntArrayRef{0, 1});
  CHECK(at::equal(sums, at::tensor({43529524, 41926179, 39185187}, at::kLong)));  // from a Python zlib PNG decoder

  const auto scan = limoe::data::read_kitti_scan(fixture("mmdet3d/demo/data/kitti/000008.bin").string());
  REQUIRE(scan.num_points() == 17238);
  const auto pairs = limoe::geometry::project_to_camera(scan.points, camera_from(read, 2, 1242, 375), 0.0, 0.0);
  CHECK(pairs.size() == 17238);
  CHECK(pairs.depth.min().item<double>() == Approx(2.61).margin(0.01));
  CHECK(pairs.depth.max().item<double>() == Approx(76.58).margin(0.01));

  // The 800-point test frame 000000 lies inside its 1224x370 palette image the same way.
  const KittiCalib calib0 = limoe::test::kitti_calib_from_derived_json(fixture("mmdet3d/derived/kitti_tests_000000_calib.json"));
  const auto scan0 = limoe::data::read_kitti_scan(fixture("mmdet3d/tests/data/kitti/training/velodyne/000000.bin").string());
  REQUIRE(scan0.num_points() == 800);
  CHECK(limoe::geometry::project_to_camera(scan0.points, camera_from(calib0, 2, 1224, 370), 0.0, 0.0).size() == 800);
}

TEST_CASE("palette PNGs are expanded to RGB", "[data][image][fixture]") {
  // Reference values from an independent PNG decoder (Python zlib + palette lookup).
  const auto p0 = fixture("mmdet3d/tests/data/kitti/training/image_2/000000.png").string();
  const at::Tensor img = limoe::data::read_image_rgb(p0);
  REQUIRE(img.scalar_type() == at::kByte);
  REQUIRE(img.sizes() == at::IntArrayRef({370, 1224, 3}));
  CHECK(at::equal(img.to(at::kLong).sum(at::IntArrayRef{0, 1}), at::tensor({36101987, 42531665, 44482103}, at::kLong)));
  CHECK(at::equal(img[0][0], at::tensor({18, 20, 19}, at::kByte)));
  CHECK(at::equal(img[100][200], at::tensor({104, 196, 244}, at::kByte)));
  CHECK(at::equal(img[369][1223], at::tensor({22, 28, 35}, at::kByte)));
  const auto size = limoe::data::read_image_size(p0);
  CHECK(size.width == 1224);
  CHECK(size.height == 370);
  const at::Tensor img7 = limoe::data::read_image_rgb(fixture("mmdet3d/tests/data/kitti/training/image_2/000007.png").string());
  REQUIRE(img7.sizes() == at::IntArrayRef({375, 1242, 3}));
  CHECK(at::equal(img7.to(at::kLong).sum(at::IntArrayRef{0, 1}), at::tensor({39454165, 41922063, 40427582}, at::kLong)));
  // A JPEG's size comes from its frame header.
  const auto jpg = limoe::data::read_image_size(
      fixture("mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__CAM_FRONT__1532402927612460.jpg").string());
  CHECK(jpg.width == 1600);
  CHECK(jpg.height == 900);
}

TEST_CASE("ring recovery finds the 64 rings of the HDL-64E scans", "[data][kitti][rings][fixture]") {
  for (const char* frame : {"000000", "000001", "000002"}) {
    INFO(frame);
    const auto scan = limoe::data::read_kitti_scan(
        fixture(std::string("squeezesegv3/sample_data/sequences/00/velodyne/") + frame + ".bin").string());
    const at::Tensor ring = limoe::data::recover_rings(scan.points, 64);
    REQUIRE(ring.size(0) == scan.num_points());
    // Independent count of the wraps: Robo3D's rule evaluated with ATen ops.
    const at::Tensor x = scan.points.select(1, 0).to(at::kDouble), y = scan.points.select(1, 1).to(at::kDouble);
    const at::Tensor u = 0.5 * (-at::atan2(y, -x) / M_PI + 1.0);
    const int64_t n = u.size(0);
    const int64_t wraps = ((u.slice(0, 0, n - 1) > 0.8) & (u.slice(0, 1, n) < 0.2)).sum().item<int64_t>();
    CHECK(wraps == 63);
    CHECK(ring.max().item<int64_t>() == 63);
    CHECK(ring[0].item<int64_t>() == 0);
    CHECK(((ring.slice(0, 1, n) - ring.slice(0, 0, n - 1)) >= 0).all().item<bool>());  // non-decreasing
    const at::Tensor elev = at::atan2(scan.points.select(1, 2).to(at::kDouble), at::sqrt(x * x + y * y)) * (180.0 / M_PI);
    double prev = 1e9;
    bool monotone = true;
    int64_t smallest = n, largest = 0;
    for (int64_t r = 0; r < 64; ++r) {
      const at::Tensor sel = elev.index({ring == r});
      smallest = std::min<int64_t>(smallest, sel.size(0));
      largest = std::max<int64_t>(largest, sel.size(0));
      const double med = sel.median().item<double>();
      if (r == 0) CHECK(med == Approx(2.6).margin(0.3));
      if (r == 63) CHECK(med == Approx(-23.7).margin(0.3));
      monotone = monotone && med < prev;
      prev = med;
    }
    CHECK(monotone);
    if (std::string(frame) == "000000") {
      CHECK(smallest >= 1126);
      CHECK(largest <= 2159);
    }
  }
}

TEST_CASE("a written KITTI layout reads back with images, class masks and calibration", "[data][kitti]") {
  const auto root = limoe::test::write_tiny_kitti(limoe::test::scratch_dir("tiny_kitti"));
  KittiOptions o;
  o.root = root.string();  // sequences = {} -> all present (07)
  o.recover_rings = true;
  KittiDataset ds(o);
  REQUIRE(ds.size() == 2);
  CHECK(ds.id(1) == "07/000001");
  const auto s = ds.get(1);
  REQUIRE(s.num_points() == 10);
  CHECK(s.points[3][0].item<float>() == 8.0f);
  // raw 40, 10, 0, 48, 50 (instance bits dropped) -> road 8, car 0, ignore 19, sidewalk 10, building 12
  CHECK(at::equal(s.labels.slice(0, 0, 5), at::tensor({8, 0, 19, 10, 12}, at::kLong)));
  REQUIRE(s.has_ring());
  REQUIRE(s.cameras.size() == 1);
  const Camera& c = s.cameras[0];
  CHECK(c.name == "image_2");
  CHECK(c.width == 64);
  CHECK(c.height == 32);
  CHECK(at::equal(c.image[5][5], at::tensor({91, 91, 91}, at::kByte)));
  REQUIRE(c.class_mask.defined());
  CHECK(c.class_mask[0][0].item<int64_t>() == 0);   // raw 10 car
  CHECK(c.class_mask[0][20].item<int64_t>() == 8);  // raw 40 road
  // P2 = [100 0 32 10; ...], Tr = axis swap: a point 10 m ahead, 1 m left lands at u = 100·(-1 + 0.1)/10 + 32.
  CHECK(c.intrinsics[0] == 100.0);
  const auto pairs = limoe::geometry::project_to_camera(at::tensor({10.0f, 1.0f, 0.0f, 0.0f}).reshape({1, 4}), c, 0.0, 0.0);
  REQUIRE(pairs.size() == 1);
  CHECK(pairs.u[0].item<double>() == Approx(23.0));
  CHECK(pairs.v[0].item<double>() == Approx(16.0));

  o.load_images = false;
  o.cameras = {"image_2"};
  const auto lite = KittiDataset(o).get(0);
  CHECK_FALSE(lite.cameras[0].image.defined());
  CHECK(lite.cameras[0].width == 64);
  o.load_labels = false;
  o.cameras = {};
  CHECK_FALSE(KittiDataset(o).get(0).has_labels());
}

// Expert-loading analysis: beam bins from rings and from elevation angles, distance bins at the
// edges, share/load against hand-computed sums, the CSV text, and the PNG chart.
#include <ATen/ATen.h>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>

#include "limoe/config/config.h"
#include "limoe/data/synthetic/world.h"
#include "stages/common/expert_loading.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
namespace an = limoe::stages::analysis;
namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A point at planar distance r and elevation `deg`.
std::vector<float> at_elevation(double r, double deg) {
  return {static_cast<float>(r), 0.0f, static_cast<float>(r * std::tan(deg * kDeg)), 0.0f};
}

at::Tensor rows(const std::vector<std::vector<float>>& r) {
  at::Tensor t = at::empty({static_cast<int64_t>(r.size()), 4});
  for (size_t i = 0; i < r.size(); ++i)
    for (size_t c = 0; c < 4; ++c) t[static_cast<int64_t>(i)][static_cast<int64_t>(c)] = r[i][c];
  return t;
}

}  // namespace

TEST_CASE("beam_bins: elevation of evenly spaced beams, ring column, auto", "[stages][analysis]") {
  an::BeamBinning b;  // 32 beams over +10 .. -30 deg: 40/31 deg apart
  const double step = 40.0 / 31.0;
  const at::Tensor p = rows({at_elevation(10, -30), at_elevation(20, -30 + step), at_elevation(5, -30 + 15 * step + 0.3 * step),
                             at_elevation(30, 10), at_elevation(30, 14), at_elevation(8, -45)});
  b.source = "elevation";
  CHECK(at::equal(an::beam_bins(p, at::Tensor(), b), at::tensor({0, 1, 15, 31, 31, 0}, at::kLong)));
  const at::Tensor ring = at::tensor({4, 5, 6, 7, 40, -1}, at::kLong);
  b.source = "auto";
  CHECK(at::equal(an::beam_bins(p, ring, b), at::tensor({4, 5, 6, 7, 31, 0}, at::kLong)));
  CHECK(at::equal(an::beam_bins(p, at::Tensor(), b), at::tensor({0, 1, 15, 31, 31, 0}, at::kLong)));
  b.source = "ring";
  CHECK_THROWS_WITH(an::beam_bins(p, at::Tensor(), b), Catch::Contains("no ring"));
  CHECK(an::beam_labels(b).size() == 32);

  // On the synthetic world (beams evenly spaced, rays hitting at the beam angle plus range noise)
  // the elevation rule recovers every beam: 32 distinct bins, each holding points.
  auto o = limoe::data::SyntheticOptions::from_preset("nuscenes-like");
  o.azimuth_steps = 200;
  o.num_cameras = 0;
  const auto scan = limoe::data::SyntheticWorld(o).generate(0);
  b.source = "elevation";
  const at::Tensor bins = an::beam_bins(scan.points, at::Tensor(), b);
  CHECK(std::get<0>(at::_unique(bins)).size(0) == 32);
  // The synthetic ring (0 = bottom beam, as the HDL-32E) agrees for nearly every point.
  REQUIRE(scan.ring.defined());
  const double agree = (bins == scan.ring.to(at::kLong)).to(at::kDouble).mean().item<double>();
  CHECK(agree > 0.95);
}

TEST_CASE("distance_bins: half-open bins at the edges, below the first edge skipped", "[stages][analysis]") {
  an::DistanceBinning d;
  d.edges = {2, 10, 25};
  const at::Tensor p = rows({{1.0f, 0, 0, 0}, {2.0f, 0, 0, 0}, {6.0f, 8.0f, 0, 0}, {0, 24.99f, 3, 0}, {25, 0, 0, 0}, {0, 300, 0, 0}});
  CHECK(at::equal(an::distance_bins(p, d), at::tensor({-1, 0, 1, 1, 2, 2}, at::kLong)));
  CHECK(an::distance_labels(d) == std::vector<std::string>{"2-10", "10-25", "25+"});
  nlohmann::json bad = {{"edges", {0, 10, 10}}};
  CHECK_THROWS_WITH(an::DistanceBinning::read(limoe::config::ConfigObject(bad, "cml.loadings.distance", "t")),
                    Catch::Contains("cml.loadings.distance.edges") && Catch::Contains("ascending"));
}

TEST_CASE("ExpertLoading: shares and loads by hand, merge, CSV, PNG chart", "[stages][analysis]") {
  an::ExpertLoading l("beam", {"0", "1", "2"}, {"range", "voxel"});
  // bin 0: (0.5, 0.5), (1, 0); bin 2: (0.2, 0.8); bin -1 and 3 skipped.
  l.add(at::tensor({0.5, 0.5, 1.0, 0.0, 0.2, 0.8, 0.3, 0.7, 0.9, 0.1}).view({5, 2}), at::tensor({0, 0, 2, -1, 3}, at::kLong));
  CHECK(l.points(0) == 2);
  CHECK(l.points(1) == 0);
  CHECK(l.points(2) == 1);
  CHECK(l.share(0, 0) == Approx(0.75));
  CHECK(l.share(0, 1) == Approx(0.25));
  CHECK(std::isnan(l.share(1, 0)));
  CHECK(l.load(0, 0) == Approx(1.5 / 1.7));
  CHECK(l.load(2, 1) == Approx(0.8 / 1.3));
  CHECK(l.load(1, 1) == 0.0);
  CHECK(l.csv() ==
        "beam,label,points,share_range,share_voxel,load_range,load_voxel\n"
        "0,0,2,0.75,0.25,0.882353,0.384615\n"
        "1,1,0,nan,nan,0,0\n"
        "2,2,1,0.2,0.8,0.117647,0.615385\n");
  an::ExpertLoading twice = l;
  twice.merge(l);
  CHECK(twice.points(0) == 4);
  CHECK(twice.share(0, 0) == Approx(0.75));
  const auto flat = twice.flat();
  an::ExpertLoading back("beam", {"0", "1", "2"}, {"range", "voxel"});
  back.set_flat(flat);
  CHECK(back.csv() == twice.csv());
  an::ExpertLoading other("distance", {"0", "1", "2"}, {"range", "voxel"});
  CHECK_THROWS(l.merge(other));
  CHECK_THROWS_WITH(l.add(at::ones({2, 3}), at::zeros({2}, at::kLong)), Catch::Contains("gates must be [N, 2]"));

  const fs::path dir = limoe::test::scratch_dir("loading_chart");
  an::write_loading(l, dir.string(), "beam", "test chart");
  CHECK(fs::exists(dir / "beam.csv"));
  const cv::Mat img = cv::imread((dir / "beam.png").string());
  REQUIRE_FALSE(img.empty());
  CHECK(img.cols >= 480);
  CHECK(img.rows > 400);
  // The chart is not blank: the range colour (green) and the voxel colour (red) are drawn.
  int green = 0, red = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto px = img.at<cv::Vec3b>(y, x);
      green += px == cv::Vec3b(80, 175, 76);
      red += px == cv::Vec3b(60, 60, 220);
    }
  CHECK(green > 100);
  CHECK(red > 100);
}

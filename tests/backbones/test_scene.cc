// Ray caster for the backbone tests: analytic ray/plane, ray/box and ray/cylinder hits.
#include "tests/backbones/test_scene.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "limoe/config/config.h"
#include "tests/support/fixtures.h"

namespace limoe::test {

namespace {

struct Box {
  double lo[3], hi[3];
  int64_t label;
};
struct Cylinder {
  double x, y, r, z0, z1;
  int64_t label;
};

constexpr double kGround = -1.7;
constexpr double kMaxRange = 40.0;

// Slab test: distance along the unit ray d to the box, or +inf.
double hit_box(const double d[3], const Box& b) {
  double t0 = 0, t1 = kMaxRange;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (0 < b.lo[a] || 0 > b.hi[a]) return INFINITY;
      continue;
    }
    double ta = b.lo[a] / d[a], tb = b.hi[a] / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return INFINITY;
  }
  return t0 > 0 ? t0 : INFINITY;
}

double hit_cylinder(const double d[3], const Cylinder& c) {
  // |t*(dx,dy) - (cx,cy)| = r
  const double a = d[0] * d[0] + d[1] * d[1];
  if (a < 1e-12) return INFINITY;
  const double bq = -2 * (d[0] * c.x + d[1] * c.y);
  const double cq = c.x * c.x + c.y * c.y - c.r * c.r;
  const double disc = bq * bq - 4 * a * cq;
  if (disc < 0) return INFINITY;
  const double t = (-bq - std::sqrt(disc)) / (2 * a);
  if (t <= 0) return INFINITY;
  const double z = t * d[2];
  return (z >= c.z0 && z <= c.z1) ? t : INFINITY;
}

}  // namespace

TestScan make_scan(int64_t beams, int64_t azimuths, double fov_up, double fov_down, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Box> boxes{
      {{-30, 9, kGround}, {30, 12, 5}, 2},     // building walls on both sides
      {{-30, -12, kGround}, {30, -9, 5}, 2},
  };
  for (int i = 0; i < 4; ++i) {  // cars on the road
    const double cx = (i < 2 ? 1 : -1) * (6 + 5 * (i % 2) + 1.5 * u(rng));
    const double cy = (i % 2 ? 2 : -2) + 0.3 * u(rng);
    boxes.push_back({{cx - 2, cy - 0.9, kGround}, {cx + 2, cy + 0.9, kGround + 1.5}, 3});
  }
  std::vector<Cylinder> poles;
  for (int i = 0; i < 6; ++i) {
    const double px = -15 + 6 * i + u(rng), py = (i % 2 ? 6 : -6) + 0.2 * u(rng);
    poles.push_back({px, py, 0.2, kGround, 4, 4});
  }
  std::normal_distribution<float> noise(0.f, 0.01f);
  std::vector<float> pts;
  std::vector<int64_t> labels, rows, cols;
  const double up = fov_up * M_PI / 180, down = fov_down * M_PI / 180;
  for (int64_t r = 0; r < beams; ++r) {
    // Row r of the range image is the band (1 - (el - down)/fov) * H in [r, r + 1): its centre.
    const double el = down + (1 - (r + 0.5) / beams) * (up - down);
    for (int64_t a = 0; a < azimuths; ++a) {
      const double az = M_PI * (1 - 2 * (a + 0.5) / azimuths);  // u = (1 - az/pi)/2 * W
      const double d[3] = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
      double best = INFINITY;
      int64_t label = -1;
      if (d[2] < -1e-6) {
        const double t = kGround / d[2];
        if (t < kMaxRange) {
          best = t;
          label = std::abs(t * d[1]) < 4.5 ? 0 : 1;
        }
      }
      for (const auto& b : boxes) {
        const double t = hit_box(d, b);
        if (t < best) best = t, label = b.label;
      }
      for (const auto& c : poles) {
        const double t = hit_cylinder(d, c);
        if (t < best) best = t, label = c.label;
      }
      if (label < 0 || best > kMaxRange) continue;
      for (int k = 0; k < 3; ++k) pts.push_back(static_cast<float>(best * d[k]) + noise(rng));
      pts.push_back(0.2f + 0.05f * static_cast<float>(u(rng)));
      labels.push_back(label);
      rows.push_back(r);
      cols.push_back(a);
    }
  }
  const int64_t n = static_cast<int64_t>(labels.size());
  TestScan s;
  s.points = at::from_blob(pts.data(), {n, 4}, at::kFloat).clone();
  s.labels = at::from_blob(labels.data(), {n}, at::kLong).clone();
  s.rows = at::from_blob(rows.data(), {n}, at::kLong).clone();
  s.cols = at::from_blob(cols.data(), {n}, at::kLong).clone();
  return s;
}

backbones::BackboneInput make_input(const std::vector<TestScan>& scans) {
  std::vector<at::Tensor> p, b;
  for (size_t i = 0; i < scans.size(); ++i) {
    p.push_back(scans[i].points);
    b.push_back(at::full({scans[i].points.size(0)}, static_cast<int64_t>(i), at::kLong));
  }
  backbones::BackboneInput in;
  in.points = at::cat(p, 0);
  in.batch_index = at::cat(b, 0);
  in.batch_size = static_cast<int64_t>(scans.size());
  return in;
}

nlohmann::json base_backbone_config(const std::string& file) {
  nlohmann::json cfg = config::load_config(source_path("configs/_base_/models/" + file).string());
  return cfg.at("model").at("backbone");
}

nlohmann::json tiny_backbone_config(const std::string& net) {
  nlohmann::json j;
  if (net == "frnet") {
    j = base_backbone_config("frnet.json");
    j["width"] = 0.25;
    j["stage_blocks"] = {1, 1, 1, 1};
    j["range"] = {{"height", kBeams}, {"width", 120}, {"fov_up", kUp}, {"fov_down", kDown}};
  } else {
    j = base_backbone_config(net + ".json");
    j["width"] = 0.25;
    j["encoder_blocks"] = {1, 1, 1, 1};
    j["decoder_blocks"] = {1, 1, 1, 1};
    j["voxel"] = {{"type", "cubic"}, {"size", {0.25, 0.25, 0.25}}, {"feature", "mean"}};
  }
  j["num_classes"] = kSceneClasses;
  return j;
}

double mean_iou(const at::Tensor& pred, const at::Tensor& target, int64_t num_classes) {
  auto p = pred.to(at::kLong).contiguous();
  auto t = target.to(at::kLong).contiguous();
  const int64_t* pp = p.data_ptr<int64_t>();
  const int64_t* tp = t.data_ptr<int64_t>();
  std::vector<int64_t> tp_(num_classes, 0), fp(num_classes, 0), fn(num_classes, 0);
  for (int64_t i = 0; i < p.numel(); ++i) {
    if (pp[i] == tp[i]) {
      ++tp_[pp[i]];
    } else {
      ++fp[pp[i]];
      ++fn[tp[i]];
    }
  }
  double sum = 0;
  int64_t present = 0;
  for (int64_t c = 0; c < num_classes; ++c) {
    const int64_t denom = tp_[c] + fp[c] + fn[c];
    if (denom == 0) continue;
    sum += static_cast<double>(tp_[c]) / static_cast<double>(denom);
    ++present;
  }
  return present ? sum / present : 0.0;
}

}  // namespace limoe::test

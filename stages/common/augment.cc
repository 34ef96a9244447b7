// Point augmentations as one 3x3 linear map, applied to the xyz columns in float32.
#include "stages/common/augment.h"

#include <ATen/ATen.h>

#include <cmath>

namespace limoe::stages {
namespace {

std::array<double, 2> read_range(config::ConfigObject& obj, const std::string& key, std::array<double, 2> fallback) {
  if (!obj.has(key)) {
    obj.get<double>(key, 0.0);  // marks the key as read
    return fallback;
  }
  auto v = obj.require<std::vector<double>>(key);
  if (v.size() != 2 || !(v[0] <= v[1]) || !std::isfinite(v[0]) || !std::isfinite(v[1]))
    obj.fail(key, "expected [lo, hi] with lo <= hi");
  return {v[0], v[1]};
}

}  // namespace

AugmentConfig AugmentConfig::read(config::ConfigObject obj) {
  AugmentConfig c;
  c.flip_x = obj.get<double>("flip_x", c.flip_x);
  c.flip_y = obj.get<double>("flip_y", c.flip_y);
  if (!(c.flip_x >= 0 && c.flip_x <= 1)) obj.fail("flip_x", "probability must be in [0, 1]");
  if (!(c.flip_y >= 0 && c.flip_y <= 1)) obj.fail("flip_y", "probability must be in [0, 1]");
  c.rotate_z_deg = read_range(obj, "rotate_z", c.rotate_z_deg);
  c.scale = read_range(obj, "scale", c.scale);
  if (!(c.scale[0] > 0)) obj.fail("scale", "must be > 0");
  obj.finish();
  return c;
}

AugmentConfig AugmentConfig::read_section(config::ConfigObject& root) {
  return root.has("augment") ? read(root.object("augment")) : AugmentConfig{};
}

AugmentConfig AugmentConfig::none() {
  AugmentConfig c;
  c.flip_x = c.flip_y = 0.0;
  c.rotate_z_deg = {0.0, 0.0};
  c.scale = {1.0, 1.0};
  return c;
}

std::array<double, 9> AugmentParams::matrix() const {
  const double fx = flip_x ? -1.0 : 1.0, fy = flip_y ? -1.0 : 1.0;
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  // scale * [[c, -s, 0], [s, c, 0], [0, 0, 1]] * diag(fx, fy, 1)
  return {scale * c * fx, -scale * s * fy, 0.0,  //
          scale * s * fx, scale * c * fy,  0.0,  //
          0.0,            0.0,             scale};
}

AugmentParams sample_augment(const AugmentConfig& cfg, Rng& rng) {
  AugmentParams p;
  p.flip_x = rng.bernoulli(cfg.flip_x);
  p.flip_y = rng.bernoulli(cfg.flip_y);
  p.angle_rad = rng.uniform(cfg.rotate_z_deg[0], cfg.rotate_z_deg[1]) * M_PI / 180.0;
  p.scale = rng.uniform(cfg.scale[0], cfg.scale[1]);
  return p;
}

data::Scan apply_augment(const data::Scan& scan, const AugmentParams& params) {
  data::Scan out = scan;
  const auto m = params.matrix();
  if (scan.points.defined() && scan.points.numel() > 0) {
    TORCH_CHECK(scan.points.dim() == 2 && scan.points.size(1) >= 3,
                "apply_augment: ", scan.source, ": points must be [N, >=3], got ", scan.points.sizes());
    // Element-wise in float32 (no BLAS): bit-identical on any thread count, and cheap at N×3.
    auto pts = scan.points.to(at::kFloat).contiguous().clone();
    auto x = scan.points.select(1, 0).to(at::kFloat), y = scan.points.select(1, 1).to(at::kFloat),
         z = scan.points.select(1, 2).to(at::kFloat);
    pts.select(1, 0).copy_(x * static_cast<float>(m[0]) + y * static_cast<float>(m[1]));
    pts.select(1, 1).copy_(x * static_cast<float>(m[3]) + y * static_cast<float>(m[4]));
    pts.select(1, 2).copy_(z * static_cast<float>(m[8]));
    out.points = pts;
  }
  // The inverse of scale*Rz*F is F*Rz^T/scale (F is its own inverse).
  const double inv_s = 1.0 / params.scale;
  std::array<double, 9> inv{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) inv[r * 3 + c] = m[c * 3 + r] * inv_s * inv_s;
  for (auto& cam : out.cameras) {
    const auto& T = cam.lidar_to_cam;
    std::array<double, 16> R = T;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 3; ++c) {
        double acc = 0.0;
        for (int k = 0; k < 3; ++k) acc += T[r * 4 + k] * inv[k * 3 + c];
        R[r * 4 + c] = acc;
      }
    cam.lidar_to_cam = R;
  }
  return out;
}

data::Scan augment_scan(const data::Scan& scan, const AugmentConfig& cfg, Rng& rng, AugmentParams* used) {
  const auto p = sample_augment(cfg, rng);
  if (used) *used = p;
  return apply_augment(scan, p);
}

}  // namespace limoe::stages

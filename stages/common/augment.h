// Seeded point-cloud augmentations of docs/architecture.md section 7 on limoe::data::Scan: random flips of
// x and y, rotation about z, uniform scaling. Not for: Robo3D corruptions or image augmentation.
#pragma once

#include <array>

#include "limoe/config/config.h"
#include "limoe/data/scan.h"
#include "stages/engine/rng.h"

namespace limoe::stages {

// "augment": {"flip_x": p, "flip_y": p, "rotate_z": [lo_deg, hi_deg], "scale": [lo, hi]}
// flip_x negates x (mirror in the y-z plane), flip_y negates y; both as SLidR's FlipAxis.
struct AugmentConfig {
  double flip_x = 0.5;
  double flip_y = 0.5;
  std::array<double, 2> rotate_z_deg{-180.0, 180.0};
  std::array<double, 2> scale{0.95, 1.05};

  static AugmentConfig read(config::ConfigObject obj);
  // The config's optional "augment" section: read() of it, or the defaults when it is absent.
  static AugmentConfig read_section(config::ConfigObject& root);
  // No change at all (p = 0, angle 0, scale 1).
  static AugmentConfig none();
};

// One draw of the augmentation, applied as p' = scale * Rz(angle) * F * p (F: the flips).
struct AugmentParams {
  bool flip_x = false;
  bool flip_y = false;
  double angle_rad = 0.0;
  double scale = 1.0;

  // The 3x3 row-major matrix scale * Rz * F.
  std::array<double, 9> matrix() const;
};

// Always consumes the same number of draws from rng (4), so later draws do not depend on the
// probabilities configured.
AugmentParams sample_augment(const AugmentConfig& cfg, Rng& rng);

// Returns a new scan: points transformed (intensity kept), every camera's lidar_to_cam composed
// with the inverse transform so projecting a transformed point hits the same pixel as before.
// The input is never modified (its tensors may be shared with a cache). ego_pose is kept as is.
data::Scan apply_augment(const data::Scan& scan, const AugmentParams& params);

// sample_augment + apply_augment.
data::Scan augment_scan(const data::Scan& scan, const AugmentConfig& cfg, Rng& rng, AugmentParams* used = nullptr);

}  // namespace limoe::stages

// Small synthetic worlds for tests: a preset's geometry with few firings and small images, and its
// nuScenes-layout copy on disk. Not for: the synthetic world itself (limoe/data/synthetic/).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "limoe/data/synthetic/world.h"

namespace limoe::test {

// The options of a test's world, set by name in one expression, e.g.
//   SmallWorld("nuscenes-like", 12).cameras(1).sweeps(2).write_nuscenes(dir, 3)
// Unset values: 180 firings per turn, no camera, the preset's scenes (10 scans each) and no sweeps.
class SmallWorld {
 public:
  explicit SmallWorld(const std::string& preset = "nuscenes-like", uint64_t seed = 0)
      : o_(data::SyntheticOptions::from_preset(preset)) {
    o_.seed = seed;
    o_.azimuth_steps = 180;
    o_.num_cameras = 0;
  }

  SmallWorld& azimuth_steps(int n) {
    o_.azimuth_steps = n;
    return *this;
  }
  // The first n cameras of the preset, width x height pixels each.
  SmallWorld& cameras(int n, int width = 64, int height = 32) {
    o_.num_cameras = n;
    o_.image_width = width;
    o_.image_height = height;
    return *this;
  }
  SmallWorld& scans_per_scene(int n) {
    o_.scans_per_scene = n;
    return *this;
  }
  // Unlabelled sweeps before every key frame but a scene's first.
  SmallWorld& sweeps(int n) {
    o_.sweeps_per_scan = n;
    return *this;
  }

  const data::SyntheticOptions& options() const { return o_; }

  // Writes `scans` key frames in the nuScenes layout under `root` and returns root.
  std::filesystem::path write_nuscenes(const std::filesystem::path& root, int64_t scans) const {
    data::write_nuscenes_layout(o_, root.string(), scans);
    return root;
  }

 private:
  data::SyntheticOptions o_;
};

}  // namespace limoe::test

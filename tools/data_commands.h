// The work behind `generate` and `inspect`, shared with `demo`.
// Not for: argument parsing (command_data.cc) or any dataset logic (limoe/data).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::tools {

struct GenerateArgs {
  std::string out;
  std::string preset = "nuscenes-like";
  std::string layout = "kitti";
  int64_t scans = 20;
  uint64_t seed = 0;
  int cameras = 1;
  int image_width = 448, image_height = 224;
  int azimuth_steps = 0;  // LiDAR firings per turn; 0 = the preset's
  int sweeps = 0;         // LiDAR-only sweeps before each key frame (nuscenes layout)
  int scans_per_scene = 10;
  std::string sequence = "00";
  bool force = false;  // write into a non-empty folder that is not an earlier generate output
};

struct InspectArgs {
  std::string path;
  std::string layout = "auto";
  std::string label_map;
  std::string label_dir = "labels";
  std::vector<std::string> sequences;
  std::string version;
  int64_t limit = 0;
  bool json = false;
  bool no_images = false;
  std::vector<std::string> cameras;  // empty: the layout's default; {"none"}: no cameras
};

void run_generate(const GenerateArgs& args);
void run_inspect(const InspectArgs& args);

}  // namespace limoe::tools

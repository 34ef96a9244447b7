// KITTI calib.txt (odometry and object layouts): the parser and every query of its result.
#include <stdexcept>
#include <string>

#include "fuzz_support.h"
#include "limoe/data/kitti_calib.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string source = "fuzzed/calib.txt";
  limoe::data::KittiCalib calib;
  try {
    calib = limoe::data::parse_kitti_calib(std::string(reinterpret_cast<const char*>(data), size), source);
  } catch (const std::runtime_error& e) {
    limoe::fuzz::require_names_source(e, source);
    return 0;
  }
  for (int cam = 0; cam < 4; ++cam) {
    try {
      calib.lidar_to_cam(cam);
      calib.intrinsics(cam);
      calib.projection(cam);
    } catch (const std::runtime_error& e) {
      limoe::fuzz::require_names_source(e, source);
    }
  }
  try {
    calib.velo_to_rect();
  } catch (const std::runtime_error& e) {
    limoe::fuzz::require_names_source(e, source);
  }
  return 0;
}

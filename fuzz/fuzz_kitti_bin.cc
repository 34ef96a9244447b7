// KITTI / SemanticKITTI velodyne .bin (4 float32 per point) and nuScenes .pcd.bin (5 float32):
// the reader every scan goes through (limoe/data/point_file.h).
#include <stdexcept>

#include "fuzz_support.h"
#include "limoe/data/point_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = limoe::fuzz::write_scratch_file("scan.bin", data, size);
  for (const int64_t floats : {4, 5}) {
    try {
      limoe::data::read_float_records(path, floats, "fuzzed scan");
    } catch (const std::runtime_error& e) {
      limoe::fuzz::require_names_source(e, path);
    }
  }
  return 0;
}

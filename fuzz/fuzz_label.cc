// SemanticKITTI .label (uint32 per point) and nuScenes lidarseg .bin (uint8 per point) readers,
// with and without an expected point count.
#include <stdexcept>

#include "fuzz_support.h"
#include "limoe/data/point_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = limoe::fuzz::write_scratch_file("scan.label", data, size);
  const int64_t expected = size > 0 ? data[0] : -1;  // sometimes right, mostly wrong
  for (const int64_t count : {int64_t{-1}, expected}) {
    try {
      limoe::data::read_semantic_kitti_labels(path, count);
    } catch (const std::runtime_error& e) {
      limoe::fuzz::require_names_source(e, path);
    }
    try {
      limoe::data::read_uint8_labels(path, count);
    } catch (const std::runtime_error& e) {
      limoe::fuzz::require_names_source(e, path);
    }
  }
  return 0;
}

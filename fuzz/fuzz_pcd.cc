// Point Cloud Library .pcd (ASCII and binary DATA, any FIELDS / SIZE / TYPE / COUNT): limoe/data/pcd_reader.h.
// An accepted file must meet the readers' column contract (point_columns_contract.h).
#include "limoe/data/pcd_reader.h"
#include "point_columns_contract.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return limoe::fuzz::fuzz_point_reader(data, size, "scan.pcd", &limoe::data::read_pcd_file);
}

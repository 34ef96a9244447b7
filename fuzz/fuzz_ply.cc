// Stanford .ply (ascii, binary little / big endian; elements before the vertices): limoe/data/ply_reader.h.
// An accepted file must meet the readers' column contract (point_columns_contract.h).
#include "limoe/data/ply_reader.h"
#include "point_columns_contract.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return limoe::fuzz::fuzz_point_reader(data, size, "scan.ply", &limoe::data::read_ply_file);
}

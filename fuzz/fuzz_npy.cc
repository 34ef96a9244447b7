// NumPy .npy (versions 1 to 3, f4 / f8 either byte order, C / Fortran order, [N, 3..5]): limoe/data/npy_reader.h.
// An accepted file must meet the readers' column contract (point_columns_contract.h).
#include "limoe/data/npy_reader.h"
#include "point_columns_contract.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return limoe::fuzz::fuzz_point_reader(data, size, "scan.npy", &limoe::data::read_npy_file);
}

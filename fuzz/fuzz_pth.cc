// Upstream PyTorch .pth checkpoints (zip + pickle): limoe/io/pth/pth_fuzz.h walks every public path.
#include "limoe/io/pth/pth_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return limoe::io::pth::fuzz_pth_bytes(data, size);
}

// A libFuzzer-ready entry point over the .pth reader and writer (no fuzzer build needed here).
// Not for: production use; it swallows the reader's expected errors.
#pragma once

#include <cstddef>
#include <cstdint>

namespace limoe::io::pth {

// Reads `data` as a .pth file; on success also finds the state dict, decodes numpy values and
// writes the tree back and reads it again. Expected errors (PthError) are swallowed; anything
// else escapes (and a crash is a bug). Always returns 0, as LLVMFuzzerTestOneInput wants:
//   extern "C" int LLVMFuzzerTestOneInput(const uint8_t* d, size_t n) { return fuzz_pth_bytes(d, n); }
int fuzz_pth_bytes(const uint8_t* data, size_t size);

}  // namespace limoe::io::pth

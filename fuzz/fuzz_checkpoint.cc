// Training checkpoints (stages/engine/checkpoint.h): header, checksum and the torch archive in it.
// An input whose first byte is odd is a payload: the target wraps it in a valid header (magic,
// version, length, checksum, as stages/engine/checkpoint.cc writes it), so the fuzzer reaches the
// archive reader behind the checksum; an even first byte means the rest is the whole file.
#include <cstring>
#include <stdexcept>
#include <string>

#include "fuzz_support.h"
#include "stages/engine/checkpoint.h"

namespace {

// The file's checksum: FNV-1a over little-endian 64-bit words, then the tail bytes.
uint64_t fnv1a_words(const uint8_t* data, size_t n) {
  uint64_t h = 0xcbf29ce484222325ULL;
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ w) * 0x100000001b3ULL;
  }
  for (; i < n; ++i) h = (h ^ data[i]) * 0x100000001b3ULL;
  return h;
}

template <typename T>
void append(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::string file;
  if (data[0] & 1) {
    file.assign("LIMOECKP", 8);
    append<uint32_t>(file, 1);
    append<uint32_t>(file, 0);
    append<uint64_t>(file, size - 1);
    append<uint64_t>(file, fnv1a_words(data + 1, size - 1));
  }
  file.append(reinterpret_cast<const char*>(data + 1), size - 1);
  const std::string path = limoe::fuzz::write_scratch_file(
      "fuzz.ckpt", reinterpret_cast<const uint8_t*>(file.data()), file.size());
  try {
    limoe::stages::is_checkpoint_file(path);
    limoe::stages::load_checkpoint(path);
  } catch (const std::runtime_error& e) {
    limoe::fuzz::require_names_source(e, path);
  }
  return 0;
}

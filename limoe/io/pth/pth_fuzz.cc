// fuzz_pth_bytes(): every public path of the reader on arbitrary bytes, then a write/read round trip.
#include "limoe/io/pth/pth_fuzz.h"

#include "limoe/io/pth/pth_file.h"

namespace limoe::io::pth {

namespace {

// Visits every value once (the tree may share nodes) and decodes numpy placeholders.
void touch(const PickleValue& v, size_t depth) {
  if (depth > 256) return;
  if (v.kind() == PickleKind::kObject) {
    try {
      numpy_to_tensor(v);
    } catch (const PthError&) {
    }
  }
  if (v.is_sequence())
    for (const auto& e : v.items()) touch(e, depth + 1);
  if (v.is_dict())
    for (const auto& [k, e] : v.entries()) touch(e, depth + 1);
}

}  // namespace

int fuzz_pth_bytes(const uint8_t* data, size_t size) {
  PthReadOptions options;
  options.max_pickle_bytes = 1 << 24;
  options.max_record_bytes = 1 << 26;
  try {
    PthFile f = read_pth_bytes(data, size, "fuzz input", options);
    touch(f.root, 0);
    try {
      find_state_dict(f.root, "fuzz input");
    } catch (const PthError&) {
    }
    try {
      dataset_classes(f.root);
    } catch (const PthError&) {
    }
    const std::string again = pth_bytes(f.root);
    read_pth_bytes(again.data(), again.size(), "fuzz round trip", options);
  } catch (const PthError&) {
  }
  return 0;
}

}  // namespace limoe::io::pth

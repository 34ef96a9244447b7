// Byte-level helpers for checkpoint tests: the envelope checkpoint.h documents, written here
// independently of checkpoint.cc, and where a zip entry's bytes lie, from the zip format itself.
// Not for: writing checkpoints (save_checkpoint does that).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace limoe::test {

// "LIMOECKP" | u32 1 | u32 0 | u64 length | u64 FNV-1a (64-bit little-endian words, then the
// tail bytes) | payload: a file load_checkpoint passes on to the archive reader.
std::string checkpoint_envelope(const std::string& payload);

// Where the data of zip entry `name` lies in `zip` (from its central directory header and local
// header); throws std::runtime_error when there is no such entry.
struct ZipEntrySpan {
  size_t offset = 0;      // first data byte
  size_t size = 0;        // stored (compressed) bytes
  size_t central = 0;     // offset of its central directory header
  int method = 0;         // 0 stored, 8 deflated
};
ZipEntrySpan zip_entry_span(const std::string& zip, const std::string& name);
// The entry names of the archive's own central directory, in its order (small zips: no ZIP64).
std::vector<std::string> zip_entry_names(const std::string& zip);

}  // namespace limoe::test

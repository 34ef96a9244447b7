// checkpoint_envelope, zip_entry_span: little-endian fields written and read byte by byte.
#include "tests/stages/checkpoint_bytes.h"

#include <cstdint>
#include <stdexcept>
#include <vector>

namespace limoe::test {
namespace {

uint64_t little_endian_at(const std::string& s, size_t at, int n) {
  uint64_t v = 0;
  for (int b = n - 1; b >= 0; --b) v = (v << 8) | static_cast<unsigned char>(s.at(at + b));
  return v;
}

}  // namespace

std::string checkpoint_envelope(const std::string& payload) {
  uint64_t h = 0xcbf29ce484222325ULL;
  size_t i = 0;
  for (; i + 8 <= payload.size(); i += 8) h = (h ^ little_endian_at(payload, i, 8)) * 0x100000001b3ULL;
  for (; i < payload.size(); ++i) h = (h ^ static_cast<unsigned char>(payload[i])) * 0x100000001b3ULL;
  std::string out = "LIMOECKP";
  auto put = [&](uint64_t v, int n) {
    for (int b = 0; b < n; ++b) out += static_cast<char>((v >> (8 * b)) & 0xFF);
  };
  put(1, 4);
  put(0, 4);
  put(payload.size(), 8);
  put(h, 8);
  return out + payload;
}

std::vector<std::string> zip_entry_names(const std::string& zip) {
  // The end record is the last PK\5\6 (a stored entry may hold another zip: a checkpoint's
  // optimizer state), and its directory is the only one read.
  const size_t end = zip.rfind("PK\x05\x06");
  if (end == std::string::npos || end + 22 > zip.size()) throw std::runtime_error("no zip end record");
  const size_t count = static_cast<size_t>(little_endian_at(zip, end + 10, 2));
  size_t p = static_cast<size_t>(little_endian_at(zip, end + 16, 4));
  std::vector<std::string> names;
  for (size_t i = 0; i < count; ++i) {
    if (zip.compare(p, 4, "PK\x01\x02") != 0) throw std::runtime_error("corrupt zip directory");
    const size_t name_len = static_cast<size_t>(little_endian_at(zip, p + 28, 2));
    names.push_back(zip.substr(p + 46, name_len));
    p += 46 + name_len + little_endian_at(zip, p + 30, 2) + little_endian_at(zip, p + 32, 2);
  }
  return names;
}

ZipEntrySpan zip_entry_span(const std::string& zip, const std::string& name) {
  const size_t end = zip.rfind("PK\x05\x06");
  if (end == std::string::npos || end + 22 > zip.size()) throw std::runtime_error("no zip end record");
  const size_t count = static_cast<size_t>(little_endian_at(zip, end + 10, 2));
  size_t p = static_cast<size_t>(little_endian_at(zip, end + 16, 4));
  for (size_t i = 0; i < count; ++i) {
    const size_t name_len = static_cast<size_t>(little_endian_at(zip, p + 28, 2));
    if (name_len == name.size() && zip.compare(p + 46, name_len, name) == 0) {
      ZipEntrySpan e;
      e.central = p;
      e.method = static_cast<int>(little_endian_at(zip, p + 10, 2));
      e.size = static_cast<size_t>(little_endian_at(zip, p + 20, 4));
      const size_t local = static_cast<size_t>(little_endian_at(zip, p + 42, 4));
      e.offset = local + 30 + little_endian_at(zip, local + 26, 2) + little_endian_at(zip, local + 28, 2);
      return e;
    }
    p += 46 + name_len + little_endian_at(zip, p + 30, 2) + little_endian_at(zip, p + 32, 2);
  }
  throw std::runtime_error("no zip entry " + name);
}

}  // namespace limoe::test

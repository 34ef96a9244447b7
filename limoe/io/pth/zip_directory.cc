// The zip central directory: end record (and its ZIP64 form), then one header per entry, every
// length checked against the bytes that hold it.
#include "limoe/io/pth/zip_directory.h"

#include <algorithm>

namespace limoe::io::pth {

uint64_t zip_le(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
  return v;
}

std::string list_zip_entries(const caffe2::serialize::ReadAdapterInterface& in, uint64_t max_entries,
                             std::vector<ZipEntry>& out) {
  const uint64_t size = in.size();
  if (size < 22) return "shorter than a zip end record (" + std::to_string(size) + " bytes)";
  const uint64_t tail_len = std::min<uint64_t>(size, 22 + 65535);
  std::vector<uint8_t> tail(tail_len);
  if (in.read(size - tail_len, tail.data(), tail_len) != tail_len) return "cannot read the zip end record";
  int64_t eocd = -1;
  for (int64_t i = static_cast<int64_t>(tail_len) - 22; i >= 0; --i)
    if (zip_le(&tail[i], 4) == 0x06054b50) {
      eocd = i;
      break;
    }
  if (eocd < 0) return "no zip end-of-central-directory record (truncated?)";
  uint64_t entries = zip_le(&tail[eocd + 10], 2);
  uint64_t cd_size = zip_le(&tail[eocd + 12], 4);
  uint64_t cd_offset = zip_le(&tail[eocd + 16], 4);
  if (entries == 0xFFFF || cd_size == 0xFFFFFFFF || cd_offset == 0xFFFFFFFF) {
    const uint64_t eocd_abs = size - tail_len + static_cast<uint64_t>(eocd);
    if (eocd_abs < 20) return "a ZIP64 end record is announced but missing";
    uint8_t loc[20];
    if (in.read(eocd_abs - 20, loc, 20) != 20 || zip_le(loc, 4) != 0x07064b50)
      return "a ZIP64 end record is announced but its locator is missing";
    const uint64_t z64 = zip_le(loc + 8, 8);
    uint8_t rec[56];
    if (z64 > size || size - z64 < 56 || in.read(z64, rec, 56) != 56 || zip_le(rec, 4) != 0x06064b50)
      return "the ZIP64 end record lies outside the file or is corrupt";
    entries = zip_le(rec + 32, 8);
    cd_size = zip_le(rec + 40, 8);
    cd_offset = zip_le(rec + 48, 8);
  }
  if (entries > max_entries)
    return "the zip directory claims " + std::to_string(entries) + " entries, more than the limit of " +
           std::to_string(max_entries);
  if (cd_offset > size || cd_size > size - cd_offset)
    return "the zip directory (" + std::to_string(cd_size) + " bytes at offset " + std::to_string(cd_offset) +
           ") lies outside the file of " + std::to_string(size) + " bytes";
  std::vector<uint8_t> cd(static_cast<size_t>(cd_size));
  if (cd_size && in.read(cd_offset, cd.data(), cd.size()) != cd.size()) return "cannot read the zip directory";
  size_t p = 0;
  for (uint64_t e = 0; e < entries; ++e) {
    const std::string which = "zip directory entry " + std::to_string(e);
    if (cd.size() - p < 46 || zip_le(&cd[p], 4) != 0x02014b50) return which + " is truncated or corrupt";
    ZipEntry z;
    z.method = static_cast<uint16_t>(zip_le(&cd[p + 10], 2));
    z.compressed = zip_le(&cd[p + 20], 4);
    z.uncompressed = zip_le(&cd[p + 24], 4);
    const size_t name_len = zip_le(&cd[p + 28], 2), extra_len = zip_le(&cd[p + 30], 2),
                 comment_len = zip_le(&cd[p + 32], 2);
    z.local_offset = zip_le(&cd[p + 42], 4);
    if (cd.size() - p - 46 < name_len + extra_len + comment_len) return which + " runs past the directory";
    z.name.assign(reinterpret_cast<const char*>(&cd[p + 46]), name_len);
    // ZIP64 extra field: 64-bit values for the fields that hold 0xFFFFFFFF, in this order.
    size_t x = p + 46 + name_len;
    const size_t x_end = x + extra_len;
    while (x + 4 <= x_end) {
      const uint64_t id = zip_le(&cd[x], 2), len = zip_le(&cd[x + 2], 2);
      if (x + 4 + len > x_end) return which + " (" + z.name + ") has a corrupt extra field";
      if (id == 0x0001) {
        size_t q = x + 4;
        auto next = [&](uint64_t& field) {
          if (field != 0xFFFFFFFF) return true;
          if (q + 8 > x + 4 + len) return false;
          field = zip_le(&cd[q], 8);
          q += 8;
          return true;
        };
        if (!next(z.uncompressed) || !next(z.compressed) || !next(z.local_offset))
          return which + " (" + z.name + ") has a short ZIP64 field";
      }
      x += 4 + len;
    }
    out.push_back(std::move(z));
    p += 46 + name_len + extra_len + comment_len;
  }
  return "";
}

}  // namespace limoe::io::pth

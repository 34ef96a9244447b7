// The central directory of a zip archive (torch.save and TorchScript archives are zips), read
// before miniz or LibTorch allocate anything, so sizes and counts can be checked first.
// Not for: extracting entries (LibTorch's PyTorchStreamReader does that).
#pragma once

#include <caffe2/serialize/read_adapter_interface.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace limoe::io::pth {

struct ZipEntry {
  std::string name;
  uint64_t compressed = 0;
  uint64_t uncompressed = 0;
  uint64_t local_offset = 0;  // of the entry's local header
  uint16_t method = 0;        // 0 stored, 8 deflated
};

// Bytes in memory as a zip input for PyTorchStreamReader and list_zip_entries: never reads
// outside [0, size); the bytes must outlive it.
class MemoryZipInput final : public caffe2::serialize::ReadAdapterInterface {
 public:
  MemoryZipInput(const void* data, size_t size) : data_(static_cast<const uint8_t*>(data)), size_(size) {}
  size_t size() const override { return size_; }
  size_t read(uint64_t pos, void* buf, size_t n, const char*) const override {
    if (pos >= size_) return 0;
    n = static_cast<size_t>(std::min<uint64_t>(n, size_ - pos));
    std::memcpy(buf, data_ + pos, n);
    return n;
  }

 private:
  const uint8_t* data_;
  size_t size_;
};

// Little-endian unsigned integer of n <= 8 bytes.
uint64_t zip_le(const uint8_t* p, int n);

// Lists the entries of the archive in `in` (ZIP64 included), in directory order. Returns "" on
// success, otherwise what is wrong ("no end-of-central-directory record", ...); `out` is then
// incomplete. Never reads outside [0, in.size()) and allocates at most the directory's size.
std::string list_zip_entries(const caffe2::serialize::ReadAdapterInterface& in, uint64_t max_entries,
                             std::vector<ZipEntry>& out);

}  // namespace limoe::io::pth

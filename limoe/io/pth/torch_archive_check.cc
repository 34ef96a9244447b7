// check_torch_archive / read_torch_archive: the zip directory and local headers against the
// bytes, then the archive's pickles through our own bounded VM, with storages viewed in place
// (the check) or copied (the reader). Entries other than the pickles and their storages (code/,
// the TorchScript source) are located, never read.
#include "limoe/io/pth/torch_archive_check.h"

#include <c10/core/CPUAllocator.h>

#include <cstring>
#include <map>
#include <unordered_map>

#include "limoe/io/pth/pickle_value.h"
#include "limoe/io/pth/zip_directory.h"

namespace limoe::io::pth {

namespace {

// One zip entry located in the bytes.
struct ArchiveRecord {
  const ZipEntry* entry = nullptr;
  const uint8_t* bytes = nullptr;  // its (stored or compressed) data
};

// Where each entry's data starts; throws the problem (without the file name) when a local
// header or the data lies outside the bytes or disagrees with the directory.
std::map<std::string, ArchiveRecord> locate_records(const uint8_t* data, size_t size,
                                                    const std::vector<ZipEntry>& entries,
                                                    const ArchiveCheckLimits& limits) {
  std::map<std::string, ArchiveRecord> out;
  for (const auto& e : entries) {
    const std::string what = "zip entry " + e.name;
    if (e.method != 0 && e.method != 8)
      throw PthError(what + " uses compression method " + std::to_string(e.method) + " (0 or 8 expected)");
    if (e.local_offset > size || size - e.local_offset < 30 || zip_le(data + e.local_offset, 4) != 0x04034b50)
      throw PthError(what + ": no local header at offset " + std::to_string(e.local_offset));
    const uint8_t* local = data + e.local_offset;
    const uint64_t name_len = zip_le(local + 26, 2), extra_len = zip_le(local + 28, 2);
    const uint64_t start = e.local_offset + 30 + name_len + extra_len;
    if (start > size) throw PthError(what + ": its local header runs past the end of the file");
    if (name_len != e.name.size() || std::memcmp(local + 30, e.name.data(), e.name.size()) != 0)
      throw PthError(what + ": its local header names another entry");
    if (e.compressed > size - start)
      throw PthError(what + " claims " + std::to_string(e.compressed) + " bytes but " + std::to_string(size - start) +
                     " remain (truncated?)");
    if (e.method == 0 && e.compressed != e.uncompressed)
      throw PthError(what + " is stored but declares " + std::to_string(e.compressed) + " bytes stored and " +
                     std::to_string(e.uncompressed) + " uncompressed");
    // LibTorch allocates the inflated size before inflating: a few compressed bytes claiming
    // gigabytes cost gigabytes. Deflate expands at most 1032 times (its longest match is 258
    // bytes for 2 bits), plus a few bytes of block headers.
    if (e.method == 8 && (e.uncompressed > limits.max_inflated_bytes || e.uncompressed > e.compressed * 1032 + 64))
      throw PthError(what + " claims " + std::to_string(e.uncompressed) + " bytes inflated from " +
                     std::to_string(e.compressed) + " (deflate expands at most 1032 times; limit " +
                     std::to_string(limits.max_inflated_bytes) + " bytes)");
    if (!out.emplace(e.name, ArchiveRecord{&e, data + start}).second) throw PthError(what + " appears twice");
  }
  return out;
}

// The stored bytes of a record as a storage: viewed in place (only looked at while the check
// runs) or copied (the values outlive the archive's bytes).
c10::Storage record_storage(const ArchiveRecord& r, bool copy) {
  const auto n = static_cast<size_t>(r.entry->uncompressed);
  if (copy) {
    c10::Storage s(c10::Storage::use_byte_size_t(), n, c10::GetCPUAllocator(), false);
    if (n) std::memcpy(s.data(), r.bytes, n);
    return s;
  }
  c10::DataPtr ptr(const_cast<uint8_t*>(r.bytes), c10::Device(c10::kCPU));
  return c10::Storage(c10::Storage::use_byte_size_t(), n, std::move(ptr), nullptr, false);
}

// Runs one pickle of the archive; its persistent ids must name stored records under `folder`.
PickleValue run_pickle(const ArchiveRecord& pickle, const std::string& top, const std::string& folder,
                       const std::map<std::string, ArchiveRecord>& records, const PickleLimits& limits,
                       bool copy_storages) {
  std::unordered_map<std::string, PickleValue> seen;  // storage key -> its tensor
  auto load_storage = [&](const PickleValue& pid) -> PickleValue {
    const StorageId id = parse_storage_id(pid);
    const std::string rec = top + "/" + folder + "/" + id.key;
    auto it = seen.find(id.key);
    if (it != seen.end()) {
      storage_tensor(id, it->second.as_tensor().storage(), rec, it->second.as_tensor());
      return it->second;
    }
    const auto r = records.find(rec);
    if (r == records.end()) throw PthError("storage record " + rec + " is missing from the archive");
    if (r->second.entry->method != 0) throw PthError("storage record " + rec + " is compressed (torch stores them)");
    PickleValue v = PickleValue::tensor(storage_tensor(id, record_storage(r->second, copy_storages), rec));
    seen.emplace(id.key, v);
    return v;
  };
  return unpickle(pickle.bytes, static_cast<size_t>(pickle.entry->uncompressed), load_storage, limits);
}

// check_torch_archive and read_torch_archive: the same checks, the values kept or dropped.
TorchArchiveValues walk_torch_archive(const void* data, size_t size, const std::string& name,
                                      const ArchiveCheckLimits& limits, bool copy_storages) {
  const auto* bytes = static_cast<const uint8_t*>(data);
  auto bad = [&](const std::string& problem) { throw PthError(name + ": malformed torch archive: " + problem); };
  if (size < 4 || std::memcmp(bytes, "PK\x03\x04", 4) != 0) bad("no zip header");
  std::vector<ZipEntry> entries;
  const std::string zip_problem = list_zip_entries(MemoryZipInput(data, size), limits.max_records, entries);
  if (!zip_problem.empty()) bad(zip_problem);
  if (entries.empty()) bad("the zip holds no entries");
  const std::string top = entries.front().name.substr(0, entries.front().name.find('/'));
  for (const auto& e : entries)
    if (e.name.size() <= top.size() + 1 || e.name.compare(0, top.size() + 1, top + "/") != 0)
      bad("zip entry " + e.name + " is not inside the archive's folder " + top + "/");
  std::map<std::string, ArchiveRecord> records;
  try {
    records = locate_records(bytes, size, entries, limits);
  } catch (const PthError& e) {
    bad(e.what());
  }
  if (!records.count(top + "/data.pkl")) bad("no data.pkl in the archive");
  TorchArchiveValues out;
  for (const char* archive : {"data", "constants"}) {
    const std::string pkl = std::string(archive) + ".pkl";
    const auto it = records.find(top + "/" + pkl);
    if (it == records.end()) continue;
    if (it->second.entry->method != 0) bad(pkl + " is compressed (torch stores it)");
    if (it->second.entry->uncompressed > limits.max_pickle_bytes)
      bad(pkl + " holds " + std::to_string(it->second.entry->uncompressed) + " bytes, more than the limit of " +
          std::to_string(limits.max_pickle_bytes));
    try {
      PickleValue v = run_pickle(it->second, top, archive, records, limits.pickle, copy_storages);
      (std::string(archive) == "data" ? out.data : out.constants) = std::move(v);
    } catch (const PthError& e) {
      bad(pkl + " " + e.what());
    }
  }
  return out;
}

}  // namespace

void check_torch_archive(const void* data, size_t size, const std::string& name, const ArchiveCheckLimits& limits) {
  walk_torch_archive(data, size, name, limits, /*copy_storages=*/false);
}

TorchArchiveValues read_torch_archive(const void* data, size_t size, const std::string& name,
                                      const ArchiveCheckLimits& limits) {
  return walk_torch_archive(data, size, name, limits, /*copy_storages=*/true);
}

}  // namespace limoe::io::pth

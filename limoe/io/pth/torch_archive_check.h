// A bounded look at a torch archive (torch::save / torch.jit.save / torch.save zip) held in
// memory, before LibTorch's own reader sees it: LibTorch's unpickler trusts the lengths in the
// pickle (a 3 kB file claiming a 1 GB string makes it allocate and zero 1 GB) and its error texts
// name no file. Not for: reading values (pth_file.h reads torch.save files; InputArchive ours).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "limoe/io/pth/unpickler.h"

namespace limoe::io::pth {

struct ArchiveCheckLimits {
  PickleLimits pickle;
  uint64_t max_pickle_bytes = uint64_t{1} << 28;  // data.pkl, constants.pkl (ours hold a few kB)
  uint64_t max_records = 1u << 20;                // zip entries
  uint64_t max_inflated_bytes = uint64_t{1} << 28;  // a compressed entry (code/), inflated
};

// Throws PthError "<name>: malformed torch archive: <problem>" unless all of this holds: the
// zip's central directory lies inside the bytes and every entry's local header and data do too
// (stored entries uncompressed as declared, compressed ones claiming no more than deflate can
// produce from their bytes and at most max_inflated_bytes, no entry twice, all below one top folder);
// <top>/data.pkl exists; data.pkl and constants.pkl (when present) are stored, at most
// max_pickle_bytes, and run through the bounded pickle VM (unpickler.h: every opcode known,
// lengths inside the pickle, memo indices stored before use, stack and nesting bounded, tensor
// views inside their storage) with every persistent id naming a stored <top>/data/<key> (or
// constants/<key>) entry that holds the storage's bytes. Reads nothing outside [data, data+size)
// and copies no storage.
void check_torch_archive(const void* data, size_t size, const std::string& name, const ArchiveCheckLimits& limits = {});

}  // namespace limoe::io::pth

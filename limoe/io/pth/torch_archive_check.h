// A bounded look at a torch archive (torch::save / torch.jit.save / torch.save zip) held in
// memory, and the values of its pickles read by the same path: LibTorch's own reader trusts the
// lengths in the pickle (a 3 kB file claiming a 1 GB string makes it allocate and zero 1 GB),
// compiles the archive's TorchScript source (code/, where a changed byte can crash its type
// parser) and names no file in its errors. Not for: torch.save files with their byteorder and
// legacy checks (pth_file.h), mapping values onto modules (stages/engine/checkpoint_reader.h).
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

// What a torch archive's pickles hold: data.pkl's root and constants.pkl's (None when absent).
// TorchScript objects (a torch::serialize::OutputArchive's modules) are placeholder objects whose
// BUILD state is the dict of their attributes; every tensor owns a copy of its storage's bytes,
// so the values outlive `data`.
struct TorchArchiveValues {
  PickleValue data;
  PickleValue constants;
};
// Reads after exactly the checks check_torch_archive makes, with its messages; the code/ entries
// (TorchScript source) are never read, compiled or run, so a garbled one does not matter.
TorchArchiveValues read_torch_archive(const void* data, size_t size, const std::string& name,
                                      const ArchiveCheckLimits& limits = {});

}  // namespace limoe::io::pth

// A bounded pickle virtual machine (protocols 0-5) that builds a PickleValue tree without Python.
// Not for: zip archives or storages (pth_file.h); it runs no code and imports nothing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>

#include "limoe/io/pth/pickle_value.h"

namespace limoe::io::pth {

// Bounds that keep a hostile or broken file from exhausting memory or the stack.
struct PickleLimits {
  size_t max_depth = 200;          // nesting of the result (containers in containers)
  size_t max_stack = size_t{1} << 22;  // values on the VM stack at once
  size_t max_marks = size_t{1} << 16;  // open MARKs at once
  size_t max_memo = size_t{1} << 24;   // memo entries
  size_t max_tensor_dims = 64;
};

// Resolves a persistent id (BINPERSID / PERSID): for torch.save, the tuple
// ('storage', <global torch.FloatStorage>, key, location, numel) -> a 1-D tensor over the whole
// storage. Throws on a bad id; the message is reported with the pickle offset.
using PersistentLoader = std::function<PickleValue(const PickleValue& pid)>;

// A checked torch persistent id: the storage's key (its record is <folder>/<key>), dtype
// (torch.UntypedStorage: bytes), element count and byte size.
struct StorageId {
  std::string key;
  at::ScalarType dtype = at::kByte;
  int64_t numel = 0;
  uint64_t bytes = 0;
};
// Throws PthError naming the problem: not a 5-tuple, not 'storage', an unknown storage type, a
// key that is not a str, a negative or impossibly large size.
StorageId parse_storage_id(const PickleValue& pid);
// What a loader hands back for `id`: a 1-D tensor over the whole `storage`. Throws PthError
// naming `record` when the storage holds fewer than id.bytes bytes, or when `earlier` (the
// tensor an earlier id with the same key gave, if defined) has another dtype or size.
at::Tensor storage_tensor(const StorageId& id, const c10::Storage& storage, const std::string& record,
                          const at::Tensor& earlier = {});

// Runs the pickle in data[0, size) and returns the value at STOP. Known globals become values
// (collections.OrderedDict, set/frozenset, _codecs.encode bytes, torch._utils._rebuild_tensor_v2
// / _rebuild_tensor / _rebuild_parameter(_with_state), torch._tensor._rebuild_from_type(_v2),
// TorchScript's torch.jit._pickle.restore_type_tag / build_{tensor,int,double,bool}list);
// every other global becomes a placeholder object or a kGlobal reference. Throws PthError
// "offset N (OPCODE): problem" on any malformed input or exceeded limit.
PickleValue unpickle(const uint8_t* data, size_t size, const PersistentLoader& load_persistent,
                     const PickleLimits& limits = {});

// A tensor viewing `storage` (a 1-D tensor over a whole storage) with the given geometry, after
// checking that every element lies inside the storage. Throws PthError naming the problem.
at::Tensor view_storage(const at::Tensor& storage, int64_t offset, const std::vector<int64_t>& sizes,
                        const std::vector<int64_t>& strides, size_t max_dims = 64);

}  // namespace limoe::io::pth

// Writes a PickleValue tree as the pickle (protocol 2) inside a torch.save archive.
// Not for: the zip container or the file (pth_file.h); only values torch.load can rebuild.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>
#include <utility>
#include <vector>

#include "limoe/io/pth/pickle_value.h"

namespace limoe::io::pth {

// One storage the pickle refers to: written to the archive as data/<key>.
struct StorageRef {
  std::string key;
  c10::Storage storage;
};

// Pickles `root` the way torch.save does (protocol 2): tensors become
// torch._utils._rebuild_tensor_v2 over persistent ids ('storage', torch.<Dtype>Storage, key,
// 'cpu', numel); tensors sharing a storage share its key; ordered dicts become
// collections.OrderedDict; placeholder objects are written back as their global + args + state.
// Values reached twice are memoised, so sharing survives. Throws PthError for non-CPU, sparse or
// quantized tensors, storages viewed with two dtypes, recursion, or nesting beyond `max_depth`.
std::string pickle_for_torch(const PickleValue& root, std::vector<StorageRef>& storages, size_t max_depth = 200);

// torch.<Name>Storage for a dtype ("FloatStorage"); throws PthError when torch has none.
std::string storage_class_name(at::ScalarType dtype);
// The dtype of torch.<Name>Storage; returns false when the name is not a typed storage.
bool storage_class_dtype(const std::string& name, at::ScalarType& dtype);

}  // namespace limoe::io::pth

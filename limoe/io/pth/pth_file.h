// Reading and writing PyTorch checkpoints (.pth, torch.save zip format) in C++ without Python:
// mmengine / mmdetection3d / FRNet / LiMoE checkpoints in, state dicts torch.load reads out.
// Not for: TorchScript archives (torch::jit::load) or mapping keys onto our modules (convert).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "limoe/io/pth/pickle_value.h"
#include "limoe/io/pth/unpickler.h"

namespace limoe::io::pth {

// Tensors by name, in file order (a PyTorch state_dict).
using StateDict = std::vector<std::pair<std::string, at::Tensor>>;

struct PthReadOptions {
  PickleLimits limits;
  uint64_t max_pickle_bytes = uint64_t{1} << 30;  // data.pkl
  uint64_t max_record_bytes = uint64_t{1} << 36;  // one storage (64 GiB)
  uint64_t max_records = 1u << 20;                // entries in the zip
};

// A decoded checkpoint.
struct PthFile {
  std::string path;
  PickleValue root;                  // the object given to torch.save
  std::string archive_name;          // the zip's top folder ("archive", "epoch_12", ...)
  std::vector<std::string> records;  // zip entries below the top folder, in zip order
  int64_t format_version = 0;        // the archive's `version` record
  size_t storages = 0;               // storages loaded (tensors sharing one count once)
};

// Reads a torch.save file (torch >= 1.6 zip format). Storages are loaded onto the CPU whatever
// their saved location ('cuda:0' too); tensors keep dtype, size, stride and offset and share
// storages as in the file. Throws PthError "<path>: <problem>" for a missing, empty, non-zip,
// truncated or corrupt file, a legacy (pre-1.6) or TorchScript file, a malformed pickle, a missing
// or too small storage record, or an exceeded limit.
PthFile read_pth(const std::string& path, const PthReadOptions& options = {});
// The same from bytes in memory; `name` stands in for the path in messages.
PthFile read_pth_bytes(const void* data, size_t size, const std::string& name, const PthReadOptions& options = {});

// The state dict of a checkpoint: root["state_dict"], else root["model"], else the root itself
// when it is a dict of tensors. Keeps file order. Throws PthError naming `name` and the key when
// none is found, a key is not a str or a value is not a tensor.
StateDict find_state_dict(const PickleValue& root, const std::string& name = "checkpoint");
// Keys with `prefix` lose it (DDP's "module."); others are kept. Throws PthError when two keys
// become equal.
StateDict strip_prefix(const StateDict& state, const std::string& prefix = "module.");

// The value at a dotted path of str keys ("meta.dataset_meta.classes"); placeholder objects are
// entered through their BUILD state dict. nullptr when absent.
const PickleValue* find_path(const PickleValue& root, const std::string& dotted);
// meta.dataset_meta.classes (list or tuple of str); empty when absent. Throws PthError when it
// is there but holds something else.
std::vector<std::string> dataset_classes(const PickleValue& root);
// A numpy ndarray (numpy.core.multiarray._reconstruct + BUILD, or protocol 5's
// numpy.core.numeric._frombuffer) or numpy scalar (numpy.core.multiarray.scalar) as a CPU tensor
// copy; nullopt when `v` is not one. Throws
// PthError for a numpy value whose dtype ATen lacks (uint16/32/64, strings, objects) or whose
// bytes do not match its shape.
std::optional<at::Tensor> numpy_to_tensor(const PickleValue& v);

// An OrderedDict of the tensors, for building a tree to write.
PickleValue state_dict_value(const StateDict& state);

// Writes {'state_dict': OrderedDict(state), <extra...>} so that torch.load returns it with the
// same keys, order, dtypes, shapes, strides and values. Atomic: a temporary file beside `path`
// is renamed over it, and removed on any failure. Throws PthError naming the path and the cause
// (e.g. "No space left on device", "Permission denied").
void write_pth(const std::string& path, const StateDict& state,
               const std::vector<std::pair<std::string, PickleValue>>& extra = {});
// Writes the bare OrderedDict (what torch.save(model.state_dict(), path) produces).
void write_pth_state_dict(const std::string& path, const StateDict& state);
// Writes any tree (dicts, lists, tensors, placeholders read from another file ...).
void write_pth_value(const std::string& path, const PickleValue& root);
// The archive bytes write_pth_value would write.
std::string pth_bytes(const PickleValue& root);

}  // namespace limoe::io::pth

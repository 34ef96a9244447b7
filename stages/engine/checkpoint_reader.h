// The torch archives our checkpoints hold, read field by field with limoe/io/pth's bounded zip and
// pickle reader, never with LibTorch's InputArchive / torch::jit::load: those compile the
// archive's TorchScript source (code/), and a changed byte there crashed LibTorch's type parser
// (docs/reliability.md section 8). Not for: the checkpoint envelope (checkpoint.h) or the optimizer
// state inside it (optimizer_state.h).
#pragma once

#include <cstddef>
#include <string>

#include "stages/engine/checkpoint.h"

namespace limoe::stages {

// The fields of the archive save_checkpoint writes after its header (payload[0, size)): format
// (must equal `format`), step, epoch, config, model, optimizer, scheduler, extra, torch_rng,
// rng_state, data_seed, each of the type the writer gives it. Throws std::runtime_error
// "<path>: malformed torch archive: ..." for a broken zip or pickle, and "<path>: unreadable
// checkpoint field "<name>": <problem>" for a missing field or one of another type or shape.
Checkpoint read_checkpoint_payload(const char* payload, size_t size, const std::string& path, int64_t format);

// The tensors of an archive torch::save(module) writes: parameters and buffers by dotted name
// (submodules' attributes flattened, in file order); other attributes ("training") are skipped.
// Throws naming `path` for a malformed archive or a root that is not a module object.
StateDict read_module_archive(const char* data, size_t size, const std::string& path);

}  // namespace limoe::stages

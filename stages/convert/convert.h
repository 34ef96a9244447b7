// `limoe_train convert`: upstream PyTorch checkpoints (.pth) <-> our checkpoints (.ckpt), with
// the config that makes our net compute upstream's function (docs/interop.md).
// Not for: the pickle/zip format (limoe/io/pth/) or the per-format naming tables (formats.cc).
#pragma once

#include <nlohmann/json.hpp>

#include <string>

namespace limoe::stages::convert {

struct ConvertOptions {
  std::string format;   // a name of upstream_formats()
  std::string input;    // .pth (import) or .ckpt / work folder (export)
  std::string output;   // .ckpt (import) or .pth (export); written atomically
  std::string dataset;  // "" = told by the upstream head's rows; else must agree with them
  bool force = false;   // replace an existing output file (never the input)
};

// .pth -> .ckpt. The checkpoint records stage "convert", the format, the source file, the
// upstream key order and class names; `eval`, `infer`, `export` and `init_from` accept it.
// Returns a summary (format, dataset, tensors, ignored upstream keys, output).
// Throws std::runtime_error naming the file and the first key that does not fit (with both
// shapes), a missing or unexpected key, or a corrupt file; nothing is left at `output` then.
nlohmann::json import_checkpoint(const ConvertOptions& options);

// .ckpt -> .pth that plain torch.load reads ({'state_dict': OrderedDict, 'meta': {...}}) and
// upstream's module loads with load_state_dict(strict=True): for a converted checkpoint the
// keys, order, shapes and values of the file it came from.
nlohmann::json export_checkpoint(const ConvertOptions& options);

}  // namespace limoe::stages::convert

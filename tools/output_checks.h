// The output checks of limoe_train's subcommands (docs/reliability.md section 1): the general
// rules live in limoe/io/output_guard.h; this adds what only the tools know (a checkpoint given as
// a work folder, and that no output ever replaces a training checkpoint, --force or not).
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "limoe/io/output_guard.h"
#include "stages/engine/checkpoint.h"

namespace limoe::tools {

// The checkpoint file a --checkpoint argument names (a work folder: its checkpoints/last.ckpt).
inline std::string checkpoint_file_of(const std::string& arg) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(arg, ec)) return (fs::path(arg) / "checkpoints" / "last.ckpt").string();
  return arg;
}

// An output file of a command: not an input, not a folder, not a training checkpoint, and an
// existing file only with --force.
inline void check_output_file(const std::string& option, const std::string& out, const std::vector<io::InputPath>& inputs,
                              bool force) {
  io::refuse_output_over_inputs(option, out, inputs, false);
  std::error_code ec;
  if (std::filesystem::is_regular_file(out, ec) && stages::is_checkpoint_file(out))
    throw std::invalid_argument(option + " " + out + ": is a training checkpoint; outputs never replace checkpoints "
                                "(--force or not): choose another " + option);
  io::refuse_existing_output_file(option, out, force);
}

}  // namespace limoe::tools

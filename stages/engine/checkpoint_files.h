// Names and publication of the files in <work_dir>/checkpoints/: step_<8 digits>.ckpt, and
// last.ckpt / best.ckpt as plain files (hard links of a step file, else copies), never symlinks.
// Not for: the checkpoint format (checkpoint.h) or when to save (hooks.h, best_checkpoint.h).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace limoe::stages {

// "step_00000048.ckpt": zero-padded so that names sort by step.
std::string checkpoint_step_file_name(int64_t step);

// Makes `dst` a plain file with the bytes of `src` (both in one folder), atomically: a reader
// sees the old `dst` or the new one. A hard link first (no extra disk; later atomic rewrites of
// either name never touch the other), a copy when the file system has no hard links. Replaces an
// older symlink too. Throws naming `dst` and the reason.
void publish_checkpoint_file(const std::filesystem::path& src, const std::filesystem::path& dst);

}  // namespace limoe::stages

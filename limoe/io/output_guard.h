// Outputs never replace inputs: the checks every command with an output path runs before it
// writes (docs/reliability.md section 1). Paths are compared after resolving symlinks
// (weakly_canonical) and, where both exist, with std::filesystem::equivalent (hard links, bind
// mounts). Not for: what a command writes (each command knows its own outputs).
#pragma once

#include <string>
#include <vector>

namespace limoe::io {

// An input of a command: the option that named it (e.g. "--checkpoint") and its path.
struct InputPath {
  std::string option;
  std::string path;
  bool exact = false;  // refuse only `out` == path (not a path inside it)
};

// True when `inner` is `outer` or lies inside the folder `outer`.
bool same_or_inside(const std::string& inner, const std::string& outer);

// Throws "<option> <out>: ..." when `out` is an input or lies inside an input folder. With
// `out_is_folder`, also when an input lies inside `out` (writing the folder could replace it).
void refuse_output_over_inputs(const std::string& option, const std::string& out, const std::vector<InputPath>& inputs,
                               bool out_is_folder);

// An output file: refuses a folder at `out`, and an existing file unless `force`.
void refuse_existing_output_file(const std::string& option, const std::string& out, bool force);

// An output folder: refuses a file at `out`, and an existing non-empty folder that holds no
// `marker` file (the mark of an earlier output of `producer`) unless `force`.
void refuse_foreign_output_folder(const std::string& option, const std::string& out, const std::string& marker,
                                  const std::string& producer, bool force);

}  // namespace limoe::io

// Where the files shipped in configs/ (label maps, robustness baselines, base model configs) are
// found: an environment override, the source tree for build-tree runs, the installed package.
// Not for: reading those files (each reader parses its own) or paths the user gives directly.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace limoe::io {

// The folders that may hold configs/<subfolder> ("" = configs/ itself), in search order:
// $env_var (when set and not empty; the folder itself), ./configs/<subfolder> of the working folder
// (only when `working_dir`), <source>/configs/<subfolder> (build-tree runs), and
// <prefix>/share/limoe/configs/<subfolder> for a program installed in <prefix>/bin.
std::vector<std::filesystem::path> resource_dirs(const std::string& subfolder, const std::string& env_var,
                                                 bool working_dir = false);

// The first `dir / name` that is a regular file, dirs in order and in each dir `names` in order.
// Throws "<what> not found (looked in <every candidate>)" when there is none.
std::string find_resource_file(const std::vector<std::filesystem::path>& dirs, const std::vector<std::string>& names,
                               const std::string& what);

}  // namespace limoe::io

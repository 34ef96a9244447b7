// Paths of the real sample scans (../shared/fixtures) and scratch folders for tests.
// Not for: generating data (the synthetic world lives in limoe/data/synthetic*).
#pragma once

#include <filesystem>
#include <string>

namespace limoe::test {

// The folder of the real sample scans: $LIMOE_FIXTURES_DIR, else the configured
// -DLIMOE_FIXTURES_DIR (default ../shared/fixtures beside the project; never copied into the repo).
std::filesystem::path fixtures_dir();
// Absolute path of `relative` inside fixtures_dir(). When that folder does not exist the test
// process prints SKIPPED and exits with 77 (ctest counts it as skipped); a missing file inside an
// existing folder throws.
std::filesystem::path fixture(const std::string& relative);

// A fresh, empty folder under the build tree, unique per call; removed by the caller or left
// for inspection after a failure.
std::filesystem::path scratch_dir(const std::string& name);

// Path of a file in the source tree (configs/, tests/data ...).
std::filesystem::path source_path(const std::string& relative);

// Path of a file in the build tree (helper executables such as tests/stages/dist_worker). Known
// at run time, not as a per-target compile definition: a path in a definition differs per clone
// and defeats ccache for every translation unit of the target.
std::filesystem::path binary_path(const std::string& relative);

}  // namespace limoe::test

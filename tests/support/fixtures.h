// Paths of the real sample scans (../shared/fixtures) and scratch folders for tests.
// Not for: generating data (the synthetic world lives in limoe/data/synthetic*).
#pragma once

#include <filesystem>
#include <string>

namespace limoe::test {

// Absolute path of `relative` inside ../shared/fixtures (never copied into the repo).
std::filesystem::path fixture(const std::string& relative);

// A fresh, empty folder under the build tree, unique per call; removed by the caller or left
// for inspection after a failure.
std::filesystem::path scratch_dir(const std::string& name);

// Path of a file in the source tree (configs/, tests/data ...).
std::filesystem::path source_path(const std::string& relative);

}  // namespace limoe::test

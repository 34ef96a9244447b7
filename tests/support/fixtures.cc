// Fixture and scratch paths for tests.
#include "tests/support/fixtures.h"

#include <atomic>
#include <cstdlib>
#include <iostream>
#include <stdexcept>
#include <unistd.h>

namespace limoe::test {

std::filesystem::path fixtures_dir() {
  const char* env = std::getenv("LIMOE_FIXTURES_DIR");
  return std::filesystem::path(env && *env ? env : LIMOE_FIXTURES_DIR);
}

std::filesystem::path fixture(const std::string& relative) {
  const std::filesystem::path dir = fixtures_dir();
  if (!std::filesystem::is_directory(dir)) {
    // No sample scans on this machine: the test is skipped, not failed (ctest: SKIP_RETURN_CODE).
    std::cout << "SKIPPED: this test reads the real sample scans, and " << dir.string()
              << " does not exist; set LIMOE_FIXTURES_DIR=<folder> (docs/fixtures.md)" << std::endl;
    std::exit(77);
  }
  std::filesystem::path p = dir / relative;
  if (!std::filesystem::exists(p))
    throw std::runtime_error("fixture missing: " + p.string() + " (the fixtures folder " + dir.string() +
                             " lacks it; docs/fixtures.md lists the files)");
  return p;
}

std::filesystem::path scratch_dir(const std::string& name) {
  static std::atomic<int> counter{0};
  std::filesystem::path p = std::filesystem::path(LIMOE_BINARY_DIR) / "test_scratch" /
                            (name + "_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

std::filesystem::path source_path(const std::string& relative) {
  return std::filesystem::path(LIMOE_SOURCE_DIR) / relative;
}

std::filesystem::path binary_path(const std::string& relative) {
  return std::filesystem::path(LIMOE_BINARY_DIR) / relative;
}

}  // namespace limoe::test

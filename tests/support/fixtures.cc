// Fixture and scratch paths for tests.
#include "tests/support/fixtures.h"

#include <atomic>
#include <stdexcept>
#include <unistd.h>

namespace limoe::test {

std::filesystem::path fixture(const std::string& relative) {
  std::filesystem::path p = std::filesystem::path(LIMOE_FIXTURES_DIR) / relative;
  if (!std::filesystem::exists(p))
    throw std::runtime_error("fixture missing: " + p.string() + " (expected ../shared/fixtures)");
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

}  // namespace limoe::test

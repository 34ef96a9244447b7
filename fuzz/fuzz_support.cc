#include "fuzz_support.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace limoe::fuzz {

const std::string& scratch_folder() {
  static const std::string folder = [] {
    namespace fs = std::filesystem;
    const fs::path base = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    const fs::path dir = base / ("limoe_fuzz_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    return dir.string();
  }();
  return folder;
}

std::string write_scratch_file(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = scratch_folder() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) throw std::logic_error("fuzz: cannot write " + path);
  return path;
}

std::vector<std::string> split_at_nul(const uint8_t* data, size_t size, size_t max_parts) {
  std::vector<std::string> parts;
  const char* text = reinterpret_cast<const char*>(data);
  size_t start = 0;
  while (parts.size() + 1 < max_parts) {
    size_t end = start;
    while (end < size && data[end] != 0) ++end;
    if (end >= size) break;
    parts.emplace_back(text + start, end - start);
    start = end + 1;
  }
  parts.emplace_back(text + start, size - start);
  return parts;
}

}  // namespace limoe::fuzz

#include <cstdio>
#include <cstdlib>

namespace limoe::fuzz {

void require_names_source(const std::exception& error, const std::string& source) {
  const std::string text = error.what();
  if (text.find(source) != std::string::npos) return;
  std::fprintf(stderr, "fuzz: the error does not name %s:\n%s\n", source.c_str(), text.c_str());
  std::abort();
}

}  // namespace limoe::fuzz

// Whole-file reads and atomic writes for the dataset readers.
#include "limoe/data/file_bytes.h"

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <system_error>

namespace limoe::data {

namespace fs = std::filesystem;

void require_file(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw std::runtime_error(path + ": " + what + " not found");
  if (!fs::is_regular_file(path, ec))
    throw std::runtime_error(path + ": " + what + " is not a regular file");
}

void require_directory(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw std::runtime_error(path + ": " + what + " folder not found");
  if (!fs::is_directory(path, ec))
    throw std::runtime_error(path + ": " + what + " is not a folder");
}

std::vector<uint8_t> read_file_bytes(const std::string& path, const std::string& what) {
  require_file(path, what);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open " + what);
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw std::runtime_error(path + ": cannot stat " + what + ": " + ec.message());
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size)))
    throw std::runtime_error(path + ": short read of " + what);
  return bytes;
}

std::string read_file_text(const std::string& path, const std::string& what) {
  const auto bytes = read_file_bytes(path, what);
  return std::string(bytes.begin(), bytes.end());
}

void write_file_atomic(const std::string& path, const void* bytes, size_t size) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(tmp + ": cannot open for writing");
    out.write(static_cast<const char*>(bytes), static_cast<std::streamsize>(size));
    out.flush();
    if (!out) throw std::runtime_error(tmp + ": write failed");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw std::runtime_error(path + ": cannot rename " + tmp + ": " + ec.message());
}

}  // namespace limoe::data

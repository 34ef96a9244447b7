// write_file_atomically(): temp file + rename in the same folder (rename is atomic on POSIX).
#include "limoe/io/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace limoe::io {
namespace {

// "<path>: write failed: No space left on device (...)": the errno of the failing write when
// there is one (a stream failure without errno, e.g. an injected one, says so).
std::string write_failure(const std::string& path, int err) {
  std::string m = path + ": write failed: " + (err ? std::string(std::strerror(err)) : std::string("stream error"));
  if (err == ENOSPC || err == EFBIG || err == EDQUOT) m += " (the disk is full or a file size limit was reached)";
  return m + "; the temporary file was removed and any earlier " + std::filesystem::path(path).filename().string() +
         " is unchanged";
}

}  // namespace

void write_file_atomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  if (target.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(target.parent_path(), ec);
    if (ec) throw std::runtime_error(path + ": cannot create folder: " + ec.message());
  }
  const std::string tmp = path + ".tmp." + std::to_string(getpid());
  try {
    {
      errno = 0;
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out)
        throw std::runtime_error(path + ": cannot open temporary file " + tmp + " for writing: " +
                                 (errno ? std::strerror(errno) : "unknown error"));
      errno = 0;
      write(out);
      out.flush();
      if (!out) throw std::runtime_error(write_failure(path, errno));
      errno = 0;
      out.close();
      if (out.fail()) throw std::runtime_error(write_failure(path, errno));
    }
    std::error_code ec;
    fs::rename(tmp, target, ec);
    if (ec) throw std::runtime_error(path + ": cannot rename temporary file: " + ec.message());
  } catch (...) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw;
  }
}

void write_text_atomically(const std::string& path, const std::string& content) {
  write_file_atomically(path, [&](std::ostream& os) { os << content; });
}

std::string read_file(const std::string& path) { return read_file(path, ""); }

std::string read_file(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw std::runtime_error(path + (what.empty() ? ": cannot open file (missing or unreadable)"
                                                  : ": " + what + " not found or unreadable"));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path + ": read error");
  return ss.str();
}

}  // namespace limoe::io

// last.ckpt / best.ckpt as hard links (or copies) of step files, published by rename.
#include "stages/engine/checkpoint_files.h"

#include <cstdio>
#include <stdexcept>
#include <system_error>
#include <unistd.h>

namespace limoe::stages {
namespace fs = std::filesystem;

std::string checkpoint_step_file_name(int64_t step) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "step_%08lld.ckpt", static_cast<long long>(step));
  return buf;
}

void publish_checkpoint_file(const fs::path& src, const fs::path& dst) {
  // *.tmp.<pid>: the trainer removes what a killed run left under this pattern.
  const fs::path tmp = dst.string() + ".tmp." + std::to_string(getpid());
  std::error_code ec;
  fs::remove(tmp, ec);
  fs::create_hard_link(src, tmp, ec);
  if (ec) {
    // FAT, some network and FUSE file systems: fall back to a full copy.
    ec.clear();
    fs::copy_file(src, tmp, fs::copy_options::overwrite_existing, ec);
    if (ec) {
      std::error_code ignored;
      fs::remove(tmp, ignored);
      throw std::runtime_error(dst.string() + ": cannot link or copy " + src.string() + ": " + ec.message());
    }
  }
  fs::rename(tmp, dst, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw std::runtime_error(dst.string() + ": cannot replace: " + ec.message());
  }
}

}  // namespace limoe::stages

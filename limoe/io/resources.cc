// The configs/ search path, and the first-match lookup that reports every place it looked.
#include "limoe/io/resources.h"

#include <unistd.h>

#include <cstdlib>
#include <stdexcept>
#include <system_error>

namespace limoe::io {
namespace {

namespace fs = std::filesystem;

// The running program's folder ("" when /proc/self/exe cannot be read).
fs::path exe_dir() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) return {};
  buf[n] = '\0';
  return fs::path(buf).parent_path();
}

// `dir / subfolder`, without a trailing separator when there is no subfolder.
fs::path below(const fs::path& dir, const std::string& subfolder) {
  return subfolder.empty() ? dir : dir / subfolder;
}

}  // namespace

std::vector<fs::path> resource_dirs(const std::string& subfolder, const std::string& env_var, bool working_dir) {
  std::vector<fs::path> dirs;
  if (!env_var.empty())
    if (const char* env = std::getenv(env_var.c_str()); env && *env) dirs.emplace_back(env);
  if (working_dir) dirs.push_back(below("configs", subfolder));
#ifdef LIMOE_SOURCE_DIR
  dirs.push_back(below(fs::path(LIMOE_SOURCE_DIR) / "configs", subfolder));
#endif
  // <prefix>/bin/limoe_train -> <prefix>/share/limoe/configs (cmake/LimoePackage.cmake).
  if (const fs::path exe = exe_dir(); !exe.empty())
    dirs.push_back(below(exe.parent_path() / "share" / "limoe" / "configs", subfolder));
  return dirs;
}

std::string find_resource_file(const std::vector<fs::path>& dirs, const std::vector<std::string>& names,
                               const std::string& what) {
  std::string tried;
  for (const auto& dir : dirs)
    for (const auto& name : names) {
      const fs::path candidate = dir / name;
      std::error_code ec;
      if (fs::is_regular_file(candidate, ec)) return candidate.string();
      tried += (tried.empty() ? "" : ", ") + candidate.string();
    }
  throw std::runtime_error(what + " not found (looked in " + tried + ")");
}

}  // namespace limoe::io

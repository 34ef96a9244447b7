// same_or_inside() and the output refusals.
#include "limoe/io/output_guard.h"

#include <filesystem>
#include <stdexcept>

namespace limoe::io {
namespace {

namespace fs = std::filesystem;

fs::path resolved(const std::string& p) {
  std::error_code ec;
  fs::path r = fs::weakly_canonical(fs::absolute(p, ec), ec);
  if (ec) r = fs::absolute(p).lexically_normal();
  return r;
}

bool equivalent_existing(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  return fs::exists(a, ec) && fs::exists(b, ec) && fs::equivalent(a, b, ec) && !ec;
}

}  // namespace

bool same_or_inside(const std::string& inner, const std::string& outer) {
  if (inner.empty() || outer.empty()) return false;
  const fs::path in = resolved(inner), out = resolved(outer);
  // Lexical containment of the resolved paths, then identity of each existing ancestor of
  // `inner` with `outer` (catches hard links and bind mounts the names do not show).
  for (fs::path p = in;; p = p.parent_path()) {
    if (p == out || equivalent_existing(p, out)) return true;
    if (p == p.root_path() || p.empty() || p == p.parent_path()) break;
  }
  return false;
}

void refuse_output_over_inputs(const std::string& option, const std::string& out, const std::vector<InputPath>& inputs,
                               bool out_is_folder) {
  for (const auto& in : inputs) {
    if (in.path.empty()) continue;
    std::error_code ec;
    const bool in_is_folder = fs::is_directory(in.path, ec);
    const bool hit = in.exact ? same_or_inside(out, in.path) && same_or_inside(in.path, out) : same_or_inside(out, in.path);
    if (hit)
      throw std::invalid_argument(option + " " + out + ": is " +
                                  (in_is_folder ? std::string(in.exact ? "the input folder " : "the input folder (or inside it) ")
                                                : std::string("the input file ")) +
                                  "given by " + in.option + " (" + in.path +
                                  "); outputs never replace inputs: choose another " + option);
    if (out_is_folder && same_or_inside(in.path, out))
      throw std::invalid_argument(option + " " + out + ": holds the input given by " + in.option + " (" + in.path +
                                  "); outputs never replace inputs: choose another " + option);
  }
}

void refuse_existing_output_file(const std::string& option, const std::string& out, bool force) {
  std::error_code ec;
  if (fs::is_directory(out, ec))
    throw std::invalid_argument(option + " " + out + ": is a folder; give a file name");
  if (fs::exists(out, ec) && !force)
    throw std::invalid_argument(option + " " + out + ": the file exists; add --force to replace it");
}

void refuse_foreign_output_folder(const std::string& option, const std::string& out, const std::string& marker,
                                  const std::string& producer, bool force) {
  std::error_code ec;
  if (!fs::exists(out, ec)) return;
  if (!fs::is_directory(out, ec))
    throw std::invalid_argument(option + " " + out + ": is a file; give a folder");
  if (fs::is_empty(out, ec) || force) return;
  if (!marker.empty() && fs::is_regular_file(fs::path(out) / marker, ec)) return;
  throw std::invalid_argument(option + " " + out + ": the folder is not empty and is not an earlier output of " +
                              producer + " (no " + marker + " in it); choose an empty or new folder, or add --force to "
                              "write into it anyway");
}

}  // namespace limoe::io

// Atomic file output: write to `path.tmp.<pid>` then rename, so a reader never sees half a file.
// Not for: streaming large outputs that must be visible while being written.
#pragma once

#include <functional>
#include <ostream>
#include <string>

namespace limoe::io {

// Calls `write` with a binary stream to a temporary file beside `path`, flushes, checks the stream
// and renames it over `path`. Creates parent folders. Throws naming `path` on any failure and
// removes the temporary file.
void write_file_atomically(const std::string& path, const std::function<void(std::ostream&)>& write);

// Convenience: the whole content at once.
void write_text_atomically(const std::string& path, const std::string& content);

// Reads a whole file; throws naming the path when it cannot be opened or read.
std::string read_file(const std::string& path);
// The same with `what` saying what the file is for: "<path>: <what> not found or unreadable".
std::string read_file(const std::string& path, const std::string& what);

}  // namespace limoe::io

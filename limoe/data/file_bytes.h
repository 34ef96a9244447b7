// Whole-file reads and atomic writes with errors that name the file (shared by the readers).
// Not for: parsing any format (each reader owns its format) or streaming large files in chunks.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::data {

// Throws std::runtime_error "<path>: <what> not found" when `path` is missing or not a file.
// `what` says what the file is for ("velodyne scan", "calibration").
void require_file(const std::string& path, const std::string& what);

// Throws std::runtime_error "<path>: <what> folder not found" when `path` is not a directory.
void require_directory(const std::string& path, const std::string& what);

// Reads the whole file; throws naming the file when it is missing or unreadable.
std::vector<uint8_t> read_file_bytes(const std::string& path, const std::string& what);

// Reads the whole file as text; same errors as read_file_bytes.
std::string read_file_text(const std::string& path, const std::string& what);

// Writes `bytes` to path + ".tmp" and renames it over `path`, so readers never see half a file.
void write_file_atomic(const std::string& path, const void* bytes, size_t size);

}  // namespace limoe::data

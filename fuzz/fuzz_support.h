// Pieces every fuzz target shares: the readers under test take paths, so an input is written to
// a per-process scratch file first (in /dev/shm when it exists: no disk I/O per execution).
#pragma once

#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>
#include <vector>

namespace limoe::fuzz {

// A scratch folder of this process, created on first use.
const std::string& scratch_folder();

// Writes `size` bytes to <scratch_folder>/<name> and returns that path.
std::string write_scratch_file(const std::string& name, const uint8_t* data, size_t size);

// The input cut at its NUL bytes into at most `max_parts` parts (the last keeps any further NULs):
// the targets that read several files at once (nuScenes tables, a config and its `_base_` files).
std::vector<std::string> split_at_nul(const uint8_t* data, size_t size, size_t max_parts);

}  // namespace limoe::fuzz

namespace limoe::fuzz {

// The contract every reader keeps on bad bytes: it throws std::runtime_error naming `source`
// (the file). Any other exception escapes (libFuzzer reports it); a message that does not name
// the file aborts with the message, so the finding shows what the user would have seen.
void require_names_source(const std::exception& error, const std::string& source);

}  // namespace limoe::fuzz

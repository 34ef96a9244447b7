// Pieces every fuzz target shares: the readers under test take paths, so an input is written to
// a per-process scratch file first (in /dev/shm when it exists: no disk I/O per execution).
#pragma once

#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>

namespace limoe::fuzz {

// A scratch folder of this process, created on first use.
const std::string& scratch_folder();

// Writes `size` bytes to <scratch_folder>/<name> and returns that path.
std::string write_scratch_file(const std::string& name, const uint8_t* data, size_t size);

}  // namespace limoe::fuzz

namespace limoe::fuzz {

// The contract every reader keeps on bad bytes: it throws std::runtime_error naming `source`
// (the file). Any other exception escapes (libFuzzer reports it); a message that does not name
// the file aborts with the message, so the finding shows what the user would have seen.
void require_names_source(const std::exception& error, const std::string& source);

}  // namespace limoe::fuzz

// JSON text parsed with an error that names where the text came from. Not for: configs
// (limoe/config/config.h: bases, overrides, strict keys) or the nuScenes tables (limoe/data/json_records.h).
#pragma once

#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "limoe/io/atomic_file.h"

namespace limoe::io {

// `text` as JSON; a syntax error throws "<origin>: invalid JSON: <the parser's message>".
inline nlohmann::json parse_json(const std::string& text, const std::string& origin) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(origin + ": invalid JSON: " + e.what());
  }
}

// The JSON file `path` (read_file's errors for a missing file, parse_json's for bad JSON).
inline nlohmann::json read_json_file(const std::string& path) { return parse_json(read_file(path), path); }

}  // namespace limoe::io

// Streaming a JSON file that holds one array of records, one record at a time (SAX), so that a
// table of millions of records never exists as one DOM (nuScenes trainval sample_data.json ~1 GB).
// Not for: small config files (parse them whole) or writing JSON.
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <functional>
#include <string>

namespace limoe::data {

// Calls on_record(record, index) for each element of the top-level array of `text`. Throws
// std::runtime_error "<origin>: malformed JSON: ..." for a syntax error and "<origin>: expected a
// JSON array of records" when the top level is not an array. Exceptions from on_record propagate.
void for_each_json_record(const std::string& text, const std::string& origin,
                          const std::function<void(const nlohmann::json&, size_t)>& on_record);

}  // namespace limoe::data

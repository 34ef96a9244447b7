// State-dict key lists as error messages show them: the first few keys, then how many in all, so
// that a checkpoint with 300 missing keys still gives a one-paragraph error.
#pragma once

#include <string>
#include <vector>

namespace limoe::stages {

inline std::string join_key_list(const std::vector<std::string>& keys, size_t max_shown = 12) {
  std::string s;
  for (size_t i = 0; i < keys.size() && i < max_shown; ++i) s += (i ? ", " : "") + keys[i];
  if (keys.size() > max_shown) s += ", ... (" + std::to_string(keys.size()) + " in all)";
  return s;
}

}  // namespace limoe::stages

// Prefix and suffix tests on file names and state-dict keys (C++17 has no std::string::ends_with).
#pragma once

#include <string>

namespace limoe::io {

inline bool starts_with(const std::string& s, const std::string& head) {
  return s.compare(0, head.size(), head) == 0;
}

inline bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace limoe::io

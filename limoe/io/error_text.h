// The text of an error as limoe_train prints it (docs/reliability.md section 3): LibTorch's C++
// backtrace cut off (c10::Error::what() carries "Exception raised from ... frame #0: ..."), no
// blank lines, no trailing space. Not for: choosing what a message says (the thrower does).
#pragma once

#include <string>

namespace limoe::io {

// `keep_backtrace` (--debug) leaves the text whole apart from blank lines.
inline std::string clean_error_text(std::string m, bool keep_backtrace = false) {
  if (!keep_backtrace) {
    for (const char* marker : {"\nException raised from", "Exception raised from ", "\nframe #0", "frame #0:"}) {
      const auto at = m.find(marker);
      if (at != std::string::npos) m.erase(at);
    }
  }
  std::string out;
  for (char c : m) {
    if (c == '\n' && (out.empty() || out.back() == '\n')) continue;
    out += c;
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ' || out.back() == '\t' || out.back() == '\r'))
    out.pop_back();
  return out.empty() ? std::string("unknown error") : out;
}

}  // namespace limoe::io

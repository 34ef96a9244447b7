// A copy of what a run prints on the console (std::cout and std::cerr) in a text file of the run
// folder, kept small: lines redrawn with '\r' (the progress bar) keep only their last state,
// terminal escape sequences are dropped, and the file stops growing at a size cap.
// Not for: the metrics log (stages/engine/metrics_log.h) or error reporting.
#pragma once

#include <cstddef>
#include <fstream>
#include <memory>
#include <streambuf>
#include <string>

namespace limoe::io {

class ConsoleLog {
 public:
  // Appends to `path` (creating its folder) from now until destruction; std::cout and std::cerr
  // still print as before. Throws naming the file when it cannot be opened. `header` is written
  // first as "# <header>".
  ConsoleLog(const std::string& path, const std::string& header, size_t max_bytes = 1 << 20);
  ~ConsoleLog();
  ConsoleLog(const ConsoleLog&) = delete;
  ConsoleLog& operator=(const ConsoleLog&) = delete;

  // Writes "error: <message>" (without a C++ backtrace) to the file only: the run's failure is
  // reported on the console after the log has closed, but belongs at the end of the log. Written
  // even when the size cap is reached.
  void record_error(const std::string& message);

  class Tee;  // the stream buffer behind each captured stream

 private:
  std::ofstream file_;
  std::unique_ptr<Tee> out_tee_, err_tee_;
  std::streambuf* old_out_ = nullptr;
  std::streambuf* old_err_ = nullptr;
};

}  // namespace limoe::io

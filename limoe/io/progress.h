// Progress reporting for long work: a bar with rate and ETA on a terminal, plain lines otherwise.
// Not for: metrics logs (JSONL logs live with the trainer).
#pragma once

#include <chrono>
#include <cstdint>
#include <ostream>
#include <string>

namespace limoe::io {

class Progress {
 public:
  // total <= 0: unknown length (no ETA). Writes to stderr unless told otherwise; on a non-terminal
  // prints one line at most every `plain_interval_s` seconds and at the end.
  Progress(std::string label, int64_t total, std::ostream* out = nullptr, double plain_interval_s = 5.0);
  ~Progress();

  // Marks `done` units finished; `extra` is shown after the rate (e.g. "loss 0.53").
  void update(int64_t done, const std::string& extra = "");
  void finish(const std::string& extra = "");

  // "12.3 s", "4 min 05 s", "1 h 02 min".
  static std::string format_duration(double seconds);

 private:
  void draw(bool final_line);

  std::string label_;
  int64_t total_;
  int64_t done_ = 0;
  std::string extra_;
  std::ostream* out_;
  bool tty_;
  bool finished_ = false;
  double plain_interval_s_;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace limoe::io

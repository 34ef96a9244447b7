// Progress: redraws one line with \r on a terminal; rate-limited plain lines in logs and CI.
#include "limoe/io/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

namespace limoe::io {

Progress::Progress(std::string label, int64_t total, std::ostream* out, double plain_interval_s)
    : label_(std::move(label)),
      total_(total),
      out_(out ? out : &std::cerr),
      tty_(out == nullptr && isatty(STDERR_FILENO) == 1),
      plain_interval_s_(plain_interval_s),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_ - std::chrono::hours(1)) {}

Progress::~Progress() {
  if (!finished_ && done_ > 0) finish();
}

std::string Progress::format_duration(double s) {
  char buf[64];
  if (!std::isfinite(s) || s < 0) return "?";
  if (s < 60) {
    std::snprintf(buf, sizeof buf, "%.1f s", s);
  } else if (s < 3600) {
    std::snprintf(buf, sizeof buf, "%d min %02d s", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%d h %02d min", static_cast<int>(s / 3600),
                  (static_cast<int>(s) % 3600) / 60);
  }
  return buf;
}

void Progress::update(int64_t done, const std::string& extra) {
  done_ = done;
  extra_ = extra;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  if ((tty_ && since >= 0.1) || (!tty_ && since >= plain_interval_s_)) draw(false);
}

void Progress::finish(const std::string& extra) {
  if (finished_) return;
  if (!extra.empty()) extra_ = extra;
  if (total_ > 0) done_ = std::max(done_, total_);
  finished_ = true;
  draw(true);
}

void Progress::draw(bool final_line) {
  last_draw_ = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(last_draw_ - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done_) / elapsed : 0.0;
  std::ostringstream line;
  line << label_ << " ";
  if (total_ > 0) {
    const double frac = std::min(1.0, static_cast<double>(done_) / static_cast<double>(total_));
    if (tty_) {
      const int width = 24, filled = static_cast<int>(frac * width);
      line << "[" << std::string(filled, '#') << std::string(width - filled, '.') << "] ";
    }
    line << done_ << "/" << total_ << " (" << static_cast<int>(frac * 100) << "%)";
  } else {
    line << done_;
  }
  char rate_buf[32];
  std::snprintf(rate_buf, sizeof rate_buf, "%.2f/s", rate);
  line << " " << rate_buf << " elapsed " << format_duration(elapsed);
  if (total_ > 0 && !final_line && rate > 0)
    line << " eta " << format_duration(static_cast<double>(total_ - done_) / rate);
  if (!extra_.empty()) line << " | " << extra_;
  if (tty_) {
    *out_ << "\r\033[K" << line.str() << (final_line ? "\n" : "") << std::flush;
  } else {
    *out_ << line.str() << "\n" << std::flush;
  }
}

}  // namespace limoe::io

// SIGINT / SIGTERM as a request to stop cleanly (docs/reliability.md section 5): while an
// InterruptGuard lives, the first such signal is only recorded (the training loop finishes its
// step, saves a checkpoint and throws Interrupted); the handler resets itself, so a second signal
// ends the process at once as usual. Not for: any other signal.
#pragma once

#include <stdexcept>
#include <string>

namespace limoe::io {

class InterruptGuard {
 public:
  InterruptGuard();   // installs the handlers (nesting is fine: the outermost restores)
  ~InterruptGuard();  // restores the previous handlers
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

  // The signal received since the outermost guard was installed (0: none).
  static int pending();
};

// "SIGINT" / "SIGTERM" / "signal N".
std::string signal_name(int signal);

// Thrown after a clean stop on a signal; the process should exit with exit_code() (128 + signal:
// 130 for SIGINT, 143 for SIGTERM, as a shell reports a process the signal ended).
class Interrupted : public std::runtime_error {
 public:
  Interrupted(int signal, const std::string& message) : std::runtime_error(message), signal_(signal) {}
  int signal() const { return signal_; }
  int exit_code() const { return 128 + signal_; }

 private:
  int signal_;
};

}  // namespace limoe::io

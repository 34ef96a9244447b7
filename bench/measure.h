// What the bench drivers share to measure a run: clocks, best-of-N timing, OpenBLAS's own thread
// count, and this process's memory (VmHWM / VmRSS). Not for: tests (nothing in the test suite is timed).
#pragma once

#include <functional>
#include <string>

namespace limoe::bench {

// CPU time of the calling thread in ms: robust to a loaded machine (time spent descheduled does not
// count), so only meaningful single-threaded.
double thread_cpu_ms();
// Monotonic wall clock in ms.
double wall_ms();
// Best of `reps` runs of fn after one untimed warm-up run, measured with `clock`.
double best_ms(int reps, double (*clock)(), const std::function<void()>& fn);

// OpenBLAS's own thread count (it ignores at::set_num_threads); -1 / no-op for another BLAS.
int blas_threads();
void set_blas_threads(int n);

// `field` ("VmHWM", "VmRSS") of /proc/self/status in MiB (0 when absent); clear_peak() restarts
// VmHWM from the current RSS.
double status_mib(const std::string& field);
void clear_peak();

}  // namespace limoe::bench

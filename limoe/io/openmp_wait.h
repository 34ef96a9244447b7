// Makes idle OpenMP threads sleep instead of spin, by re-executing the process once with
// OMP_WAIT_POLICY=PASSIVE. Call first thing in main(). Not for: thread counts (runtime.h).
#pragma once

#include <unistd.h>

#include <cstdlib>

namespace limoe::io {

// Why a re-exec: libgomp reads OMP_WAIT_POLICY once, when it is loaded (before main runs), so
// setting it later has no effect. Its default lets an idle worker spin long after each parallel
// region; on 2 cores that spinning worker takes the core OpenBLAS's second thread needs (and
// OpenBLAS's idle threads do the same back), and a tiny-FRNet training step ran ~17x slower
// (the overfit test: 252 s with the default, 15 s passive; docs/benchmarks.md). A policy the user
// set is kept; LIMOE_KEEP_OMP_WAIT=1 skips the re-exec. If exec fails the process carries on.
inline void ensure_passive_openmp_wait(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr || std::getenv("LIMOE_KEEP_OMP_WAIT") != nullptr) return;
  if (setenv("OMP_WAIT_POLICY", "PASSIVE", 1) != 0) return;
  execv("/proc/self/exe", argv);
}

}  // namespace limoe::io

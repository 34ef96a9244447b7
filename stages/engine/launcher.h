// Starting N local processes of the current binary for data-parallel training on one machine.
// Not for: joining a multi-host run (each host starts its ranks with --world-size/--rank and
// init_distributed) or the collectives themselves (distributed.h).
#pragma once

#include <string>
#include <vector>

namespace limoe::stages {

// Re-executes /proc/self/exe nproc times with argv[1..] minus any "--nproc N" / "--nproc=N",
// plus "--world-size N --rank r --master-addr 127.0.0.1 --master-port P" (P: a free local port),
// and with LIMOE_WORLD_SIZE, LIMOE_RANK, LIMOE_MASTER_ADDR, LIMOE_MASTER_PORT in the environment.
// Waits for all; when one fails the others are sent SIGTERM (they would otherwise block in a
// collective until the timeout). Returns 0 when every child exits 0, else the first failing
// child's exit code (128 + signal for a signal, 1 if that would be 0).
int launch_local_processes(int nproc, int argc, char** argv);

// The child's argument list launch_local_processes builds (argv[0] kept); for tests and docs.
std::vector<std::string> child_arguments(int argc, char** argv, int nproc, int rank, int port);

// A TCP port on 127.0.0.1 that was free a moment ago (bind to port 0, read it, close).
int find_free_port();

}  // namespace limoe::stages

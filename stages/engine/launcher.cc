// launch_local_processes(): fork + execve of /proc/self/exe. Everything the child needs (argv,
// envp) is built before fork(), because only async-signal-safe calls are allowed between fork
// and exec in a process that may already run threads (OpenMP, loaders).
#include "stages/engine/launcher.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <iostream>
#include <stdexcept>

extern char** environ;

namespace limoe::stages {

int find_free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error(std::string("find_free_port: socket: ") + std::strerror(errno));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof addr;
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    const std::string err = std::strerror(errno);
    close(fd);
    throw std::runtime_error("find_free_port: " + err);
  }
  close(fd);
  return ntohs(addr.sin_port);
}

std::vector<std::string> child_arguments(int argc, char** argv, int nproc, int rank, int port) {
  std::vector<std::string> args;
  args.emplace_back(argc > 0 ? argv[0] : "limoe");
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--nproc") {
      ++i;  // and its value
      continue;
    }
    if (a.rfind("--nproc=", 0) == 0) continue;
    args.push_back(a);
  }
  for (const auto& extra : {std::string("--world-size"), std::to_string(nproc), std::string("--rank"),
                            std::to_string(rank), std::string("--master-addr"), std::string("127.0.0.1"),
                            std::string("--master-port"), std::to_string(port)})
    args.push_back(extra);
  return args;
}

int launch_local_processes(int nproc, int argc, char** argv) {
  if (nproc < 1) throw std::runtime_error("--nproc must be >= 1, got " + std::to_string(nproc));
  const int port = find_free_port();

  // Environment: ours minus stale LIMOE_* rendezvous variables, plus this run's.
  std::vector<std::string> base_env;
  for (char** e = environ; e && *e; ++e) {
    const std::string kv = *e;
    if (kv.rfind("LIMOE_WORLD_SIZE=", 0) == 0 || kv.rfind("LIMOE_RANK=", 0) == 0 ||
        kv.rfind("LIMOE_MASTER_ADDR=", 0) == 0 || kv.rfind("LIMOE_MASTER_PORT=", 0) == 0)
      continue;
    base_env.push_back(kv);
  }

  std::vector<pid_t> pids;
  std::cout.flush();
  std::cerr.flush();
  for (int rank = 0; rank < nproc; ++rank) {
    std::vector<std::string> args = child_arguments(argc, argv, nproc, rank, port);
    std::vector<std::string> env = base_env;
    env.push_back("LIMOE_WORLD_SIZE=" + std::to_string(nproc));
    env.push_back("LIMOE_RANK=" + std::to_string(rank));
    env.push_back("LIMOE_MASTER_ADDR=127.0.0.1");
    env.push_back("LIMOE_MASTER_PORT=" + std::to_string(port));
    std::vector<char*> cargs, cenv;
    for (auto& a : args) cargs.push_back(a.data());
    cargs.push_back(nullptr);
    for (auto& e : env) cenv.push_back(e.data());
    cenv.push_back(nullptr);

    const pid_t pid = fork();
    if (pid < 0) {
      const std::string err = std::strerror(errno);
      for (pid_t p : pids) kill(p, SIGTERM);
      for (pid_t p : pids) waitpid(p, nullptr, 0);
      throw std::runtime_error("launch_local_processes: fork failed for rank " + std::to_string(rank) + ": " + err);
    }
    if (pid == 0) {
      execve("/proc/self/exe", cargs.data(), cenv.data());
      const char msg[] = "launch_local_processes: execve(/proc/self/exe) failed\n";
      ssize_t ignored = write(STDERR_FILENO, msg, sizeof msg - 1);
      (void)ignored;
      _exit(127);
    }
    pids.push_back(pid);
  }

  // Poll our own children only: waitpid(-1) could reap a child the caller started itself.
  int result = 0;
  size_t running = pids.size();
  std::vector<bool> done(pids.size(), false);
  while (running > 0) {
    bool reaped = false;
    for (size_t idx = 0; idx < pids.size(); ++idx) {
      if (done[idx]) continue;
      int status = 0;
      const pid_t r = waitpid(pids[idx], &status, WNOHANG);
      if (r == 0 || (r < 0 && errno == EINTR)) continue;
      done[idx] = true;
      --running;
      reaped = true;
      int code = 1;
      if (r > 0 && WIFEXITED(status)) code = WEXITSTATUS(status);
      else if (r > 0 && WIFSIGNALED(status)) code = 128 + WTERMSIG(status);
      if (code != 0 && result == 0) {
        result = code;
        std::cerr << "launch_local_processes: rank " << idx << " failed (exit status " << code
                  << "); stopping the other ranks\n";
        for (size_t j = 0; j < pids.size(); ++j)
          if (!done[j]) kill(pids[j], SIGTERM);
      }
    }
    if (!reaped) usleep(20000);
  }
  return result;
}

}  // namespace limoe::stages

// Data parallel: 2 processes with batch b reach the weights of 1 process with batch 2b, through
// the launcher (TCPStore) and through a FileStore; a failing rank fails the launch.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "stages/engine/checkpoint.h"
#include "stages/engine/distributed.h"
#include "stages/engine/launcher.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;

// The worker executable built beside this test (tests/stages/CMakeLists.txt).
std::string dist_worker_path() { return limoe::test::binary_path("tests/stages/dist_worker").string(); }

int run(const std::vector<std::string>& args) {
  std::string cmd = dist_worker_path();
  for (const auto& a : args) cmd += " '" + a + "'";
  cmd += " > /dev/null";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

// Starts one dist_worker without waiting (fork + exec before any torch thread work in the child).
// With `stderr_path`, the child's stderr goes to that file.
pid_t spawn(const std::vector<std::string>& args, const std::string& stderr_path = "") {
  std::vector<std::string> all{dist_worker_path()};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    if (!stderr_path.empty()) {
      const int fd = open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) dup2(fd, 2);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

limoe::stages::StateDict final_weights(const fs::path& dir) {
  return limoe::stages::load_checkpoint((dir / "checkpoints" / "last.ckpt").string()).model;
}

double max_abs_diff(const limoe::stages::StateDict& a, const limoe::stages::StateDict& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    REQUIRE(a[i].first == b[i].first);
    m = std::max(m, (a[i].second - b[i].second).abs().max().item<double>());
  }
  return m;
}

}  // namespace

TEST_CASE("Two processes with batch b reach the weights of one process with batch 2b",
          "[stages][distributed][slow]") {
  const auto dir = limoe::test::scratch_dir("ddp");
  REQUIRE(run({"--out", (dir / "single").string(), "--batch", "8", "--steps", "6"}) == 0);
  REQUIRE(run({"--out", (dir / "two_tcp").string(), "--batch", "4", "--steps", "6", "--nproc", "2"}) == 0);

  // FileStore rendezvous, both ranks started by the test.
  const std::string store = (dir / "store").string();
  const auto out_fs = (dir / "two_file").string();
  std::vector<pid_t> pids;
  for (int r = 0; r < 2; ++r)
    pids.push_back(spawn({"--out", out_fs, "--batch", "4", "--steps", "6", "--world-size", "2", "--rank",
                          std::to_string(r), "--store-file", store}));
  for (pid_t p : pids) {
    int status = 0;
    waitpid(p, &status, 0);
    CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 0));
  }

  const auto single = final_weights(dir / "single");
  const auto tcp = final_weights(dir / "two_tcp");
  const auto file = final_weights(out_fs);
  CHECK(max_abs_diff(single, tcp) < 1e-5);
  CHECK(max_abs_diff(single, file) < 1e-5);
  // The comparison has teeth: one process with batch b (half the data per step) ends elsewhere.
  REQUIRE(run({"--out", (dir / "single_b").string(), "--batch", "4", "--steps", "6"}) == 0);
  CHECK(max_abs_diff(single, final_weights(dir / "single_b")) > 1e-3);
}

TEST_CASE("The launcher strips --nproc, adds the rank arguments and reports a failing rank",
          "[stages][distributed][errors]") {
  std::vector<std::string> argv_s{"limoe_train", "pretrain", "--nproc", "2", "--config", "c.json", "--nproc=3"};
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  const auto args = limoe::stages::child_arguments(static_cast<int>(argv.size()), argv.data(), 2, 1, 29600);
  CHECK(args == std::vector<std::string>{"limoe_train", "pretrain", "--config", "c.json", "--world-size", "2",
                                         "--rank", "1", "--master-addr", "127.0.0.1", "--master-port", "29600"});
  const auto dir = limoe::test::scratch_dir("ddp_fail");
  CHECK(run({"--out", dir.string(), "--batch", "4", "--nproc", "2", "--fail-rank", "1"}) != 0);
  CHECK_THROWS_WITH(limoe::stages::init_distributed(2, 5, "127.0.0.1", 1), Catch::Contains("rank 5 outside [0, 2)"));
  // The environment a launched child sees.
  setenv("LIMOE_WORLD_SIZE", "4", 1);
  setenv("LIMOE_RANK", "3", 1);
  setenv("LIMOE_MASTER_PORT", "29555", 1);
  const auto env = limoe::stages::DistributedOptions::from_env();
  CHECK(env.world_size == 4);
  CHECK(env.rank == 3);
  CHECK(env.master_port == 29555);
  CHECK(env.master_addr == "127.0.0.1");
  setenv("LIMOE_RANK", "x1", 1);
  CHECK_THROWS_WITH(limoe::stages::DistributedOptions::from_env(), Catch::Contains("LIMOE_RANK=\"x1\" is not an integer"));
  unsetenv("LIMOE_WORLD_SIZE");
  unsetenv("LIMOE_RANK");
  unsetenv("LIMOE_MASTER_PORT");
  const int port = limoe::stages::find_free_port();
  CHECK(port > 0);
  CHECK(port < 65536);
}

TEST_CASE("A checkpoint the lead cannot write ends every rank with an error, not a wait",
          "[stages][distributed][errors][reliability]") {
  const auto dir = limoe::test::scratch_dir("ddp_save_fails");
  // A non-empty folder where rank 0 renames the final checkpoint (step 4): the write fails on
  // the lead only (the other ranks never write). Rank 1 used to wait in the barrier after the
  // save until the group timed out; now it learns the lead's outcome from the collective and
  // says so (a timeout would say something else).
  const fs::path blocker = dir / "run" / "checkpoints" / "step_00000004.ckpt";
  fs::create_directories(blocker);
  std::ofstream(blocker / "keep") << "x";
  const std::string store = (dir / "store").string();
  std::vector<std::string> errors;
  std::vector<pid_t> pids;
  for (int r = 0; r < 2; ++r) {
    errors.push_back((dir / ("rank" + std::to_string(r) + ".err")).string());
    pids.push_back(spawn({"--out", (dir / "run").string(), "--batch", "4", "--steps", "4", "--world-size", "2",
                          "--rank", std::to_string(r), "--store-file", store},
                         errors.back()));
  }
  std::vector<std::string> text;
  for (size_t r = 0; r < pids.size(); ++r) {
    int status = 0;
    waitpid(pids[r], &status, 0);
    CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 1));
    std::ifstream in(errors[r]);
    text.emplace_back((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }
  INFO("rank 0: " << text[0] << "\nrank 1: " << text[1]);
  CHECK_THAT(text[0], Catch::Contains("checkpoint of step 4 not saved: " + blocker.string()));
  CHECK_THAT(text[1], Catch::Contains("checkpoint of step 4 not saved: " + blocker.string() +
                                      ": rank 0 could not write this checkpoint (its own message says why); rank 1 stops"));
  CHECK(fs::exists(blocker / "keep"));
}

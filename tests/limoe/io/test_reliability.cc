// docs/reliability.md: the atomic writer's failure path (an injected stream failure and a real
// EFBIG from a file size limit), outputs never replacing inputs, the work-folder lock, the stop
// signals and the error text limoe_train prints.
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "limoe/io/atomic_file.h"
#include "limoe/io/dir_lock.h"
#include "limoe/io/error_text.h"
#include "limoe/io/interrupt.h"
#include "limoe/io/output_guard.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;
namespace io = limoe::io;

namespace {
int temporaries_in(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().filename().string().find(".tmp.") != std::string::npos;
  return n;
}
}  // namespace

TEST_CASE("a failing write keeps the earlier file and removes the temporary one", "[io][reliability]") {
  const fs::path dir = limoe::test::scratch_dir("reliability_atomic");
  const std::string path = (dir / "state.bin").string();
  io::write_text_atomically(path, "previous");
  // An injected failure: the stream goes bad half-way, as a write into a full disk does.
  CHECK_THROWS_WITH(io::write_file_atomically(path,
                                              [](std::ostream& os) {
                                                os << "half";
                                                os.setstate(std::ios::badbit);
                                              }),
                    Catch::Contains("state.bin: write failed") && Catch::Contains("is unchanged"));
  CHECK(io::read_file(path) == "previous");
  CHECK(temporaries_in(dir) == 0);
}

TEST_CASE("a real EFBIG (file size limit) is reported with the OS's reason", "[io][reliability]") {
  const fs::path dir = limoe::test::scratch_dir("reliability_efbig");
  const std::string path = (dir / "big.bin").string();
  io::write_text_atomically(path, "previous");
  struct rlimit old {};
  REQUIRE(getrlimit(RLIMIT_FSIZE, &old) == 0);
  auto* old_handler = signal(SIGXFSZ, SIG_IGN);
  struct rlimit small = old;
  small.rlim_cur = 4096;
  REQUIRE(setrlimit(RLIMIT_FSIZE, &small) == 0);
  std::string error;
  try {
    io::write_file_atomically(path, [](std::ostream& os) {
      const std::string chunk(1 << 16, 'x');
      for (int i = 0; i < 16; ++i) os.write(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    });
  } catch (const std::exception& e) {
    error = e.what();
  }
  setrlimit(RLIMIT_FSIZE, &old);
  signal(SIGXFSZ, old_handler);
  CHECK_THAT(error, Catch::Contains("big.bin: write failed: File too large") &&
                        Catch::Contains("the disk is full or a file size limit was reached"));
  CHECK(io::read_file(path) == "previous");
  CHECK(temporaries_in(dir) == 0);
}

TEST_CASE("same_or_inside sees through symlinks and hard links", "[io][reliability]") {
  const fs::path dir = limoe::test::scratch_dir("reliability_paths");
  fs::create_directories(dir / "data" / "velodyne");
  io::write_text_atomically((dir / "data" / "a.ckpt").string(), "x");
  std::error_code ec;
  fs::remove(dir / "link", ec);
  fs::remove(dir / "hard.ckpt", ec);
  fs::create_directory_symlink(dir / "data", dir / "link");
  fs::create_hard_link(dir / "data" / "a.ckpt", dir / "hard.ckpt");
  CHECK(io::same_or_inside((dir / "data").string(), (dir / "data").string()));
  CHECK(io::same_or_inside((dir / "data" / "velodyne" / "new").string(), (dir / "data").string()));
  CHECK(io::same_or_inside((dir / "link" / "velodyne").string(), (dir / "data").string()));
  CHECK(io::same_or_inside((dir / "data" / "./velodyne/../velodyne").string(), (dir / "data" / "velodyne").string()));
  CHECK(io::same_or_inside((dir / "hard.ckpt").string(), (dir / "data" / "a.ckpt").string()));
  CHECK_FALSE(io::same_or_inside((dir / "data").string(), (dir / "data" / "velodyne").string()));
  CHECK_FALSE(io::same_or_inside((dir / "database").string(), (dir / "data").string()));
  CHECK_FALSE(io::same_or_inside("", (dir / "data").string()));
}

TEST_CASE("outputs are refused over inputs, over existing files and into foreign folders", "[io][reliability]") {
  const fs::path dir = limoe::test::scratch_dir("reliability_outputs");
  fs::create_directories(dir / "data" / "labels");
  fs::create_directories(dir / "mine");
  io::write_text_atomically((dir / "model.ckpt").string(), "x");
  io::write_text_atomically((dir / "mine" / "predictions.json").string(), "{}");
  const std::vector<io::InputPath> inputs{{"--checkpoint", (dir / "model.ckpt").string()}, {"--data", (dir / "data").string()}};
  CHECK_THROWS_WITH(io::refuse_output_over_inputs("--out", (dir / "model.ckpt").string(), inputs, false),
                    Catch::Contains("--out") && Catch::Contains("the input file given by --checkpoint"));
  CHECK_THROWS_WITH(io::refuse_output_over_inputs("--out", (dir / "data" / "labels").string(), inputs, false),
                    Catch::Contains("the input folder (or inside it) given by --data"));
  CHECK_THROWS_WITH(io::refuse_output_over_inputs("--output", dir.string(), inputs, true),
                    Catch::Contains("holds the input given by --checkpoint"));
  CHECK_NOTHROW(io::refuse_output_over_inputs("--out", (dir / "eval.json").string(), inputs, false));
  CHECK_THROWS_WITH(io::refuse_existing_output_file("--out", (dir / "model.ckpt").string(), false),
                    Catch::Contains("add --force"));
  CHECK_NOTHROW(io::refuse_existing_output_file("--out", (dir / "model.ckpt").string(), true));
  CHECK_THROWS_WITH(io::refuse_existing_output_file("--out", (dir / "data").string(), true), Catch::Contains("is a folder"));
  CHECK_THROWS_WITH(io::refuse_foreign_output_folder("--out", (dir / "data").string(), "predictions.json", "infer", false),
                    Catch::Contains("not an earlier output of infer") && Catch::Contains("--force"));
  CHECK_NOTHROW(io::refuse_foreign_output_folder("--out", (dir / "data").string(), "predictions.json", "infer", true));
  CHECK_NOTHROW(io::refuse_foreign_output_folder("--out", (dir / "mine").string(), "predictions.json", "infer", false));
  CHECK_NOTHROW(io::refuse_foreign_output_folder("--out", (dir / "new").string(), "predictions.json", "infer", false));
}

TEST_CASE("one DirLock per folder: the second is refused naming the owner, the lock dies with it", "[io][reliability]") {
  const fs::path dir = limoe::test::scratch_dir("reliability_lock");
  {
    io::DirLock first(dir.string(), "training run");
    CHECK_THROWS_WITH(io::DirLock(dir.string(), "training run"),
                      Catch::Contains("another training run is using this folder") &&
                          Catch::Contains("pid " + std::to_string(getpid())));
  }
  CHECK_NOTHROW(io::DirLock(dir.string(), "training run"));  // the stale .lock file is no obstacle
}

TEST_CASE("InterruptGuard records SIGINT / SIGTERM instead of dying, and restores the handlers", "[io][reliability]") {
  struct sigaction before {};
  sigaction(SIGTERM, nullptr, &before);  // Catch installs its own handler: that one comes back
  {
    io::InterruptGuard guard;
    CHECK(io::InterruptGuard::pending() == 0);
    raise(SIGTERM);
    CHECK(io::InterruptGuard::pending() == SIGTERM);
  }
  struct sigaction now {};
  sigaction(SIGTERM, nullptr, &now);
  CHECK(now.sa_handler == before.sa_handler);
  const io::Interrupted e(SIGINT, "x");
  CHECK(e.exit_code() == 130);
  CHECK(io::signal_name(SIGTERM) == "SIGTERM");
}

TEST_CASE("error text: c10 backtraces cut unless kept, no blank lines", "[io][reliability]") {
  const std::string c10 =
      "Expected all tensors to be on the same device\nException raised from check at /x/y.cpp:12 (most recent call "
      "first):\nframe #0: c10::Error::Error() + 0x1\nframe #1: at::foo()\n";
  CHECK(io::clean_error_text(c10) == "Expected all tensors to be on the same device");
  CHECK(io::clean_error_text(c10, true).find("frame #1") != std::string::npos);
  CHECK(io::clean_error_text("a\n\n\nb \n") == "a\nb");
  CHECK(io::clean_error_text("wrapped: frame #0: 0x1 in foo") == "wrapped:");
  CHECK(io::clean_error_text("") == "unknown error");
}

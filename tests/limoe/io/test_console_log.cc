// ConsoleLog: the console text of a run copied into a file, '\r'-redrawn lines reduced to their
// last state, escape sequences dropped, the size capped.
#include <filesystem>
#include <iostream>
#include <string>

#include "limoe/io/atomic_file.h"
#include "limoe/io/console_log.h"
#include "tests/support/fixtures.h"

#include <catch2/catch.hpp>

TEST_CASE("console log keeps finished lines of cout and cerr, last state of redrawn lines", "[io][console_log]") {
  const auto path = (limoe::test::scratch_dir("console_log") / "run" / "console.log").string();
  {
    limoe::io::ConsoleLog log(path, "limoe_train probe -c x.json");
    std::cerr << "[train] start\n";
    std::cerr << "\r\033[Ktrain 1/3" << std::flush << "\r\033[Ktrain 2/3" << std::flush << "\r\033[Ktrain 3/3\n";
    std::cout << "{\"miou\": 1}\n";
    std::cerr << "unfinished";
  }
  CHECK(limoe::io::read_file(path) ==
        "# limoe_train probe -c x.json\n[train] start\ntrain 3/3\n{\"miou\": 1}\nunfinished\n");
  {
    limoe::io::ConsoleLog log(path, "second run", 10);
    std::cerr << "0123456789abcdef\n" << "more\n";
  }
  const std::string text = limoe::io::read_file(path);
  CHECK(text.find("# second run\n# console.log cut at 10 bytes\n") != std::string::npos);
  CHECK(text.find("more") == std::string::npos);
  {
    // The failure goes to the end of the file (past the cap), without the C++ backtrace, and not
    // to the console (the caller reports it there once).
    limoe::io::ConsoleLog log(path, "third run", 10);
    std::cerr << "0123456789abcdef\n" << "half a line";
    log.record_error("data.train.root: folder not found\nException raised from f at x.cpp:1\nframe #0: g()");
  }
  const std::string after = limoe::io::read_file(path);
  CHECK(after.size() > text.size());
  CHECK(after.substr(text.size()).find("error: data.train.root: folder not found\n") != std::string::npos);
  CHECK(after.find("frame #0") == std::string::npos);
}

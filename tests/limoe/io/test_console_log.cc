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
}

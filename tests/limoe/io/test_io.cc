// Atomic writes and progress output.
#include <filesystem>
#include <sstream>

#include "limoe/io/atomic_file.h"
#include "limoe/io/progress.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

TEST_CASE("atomic writes replace the file whole and leave no temp file", "[io]") {
  auto dir = limoe::test::scratch_dir("atomic");
  const std::string path = (dir / "sub" / "out.txt").string();
  limoe::io::write_text_atomically(path, "first");
  limoe::io::write_text_atomically(path, "second");
  CHECK(limoe::io::read_file(path) == "second");
  // A writer that throws leaves the old content and no temporary file.
  CHECK_THROWS(limoe::io::write_file_atomically(path, [](std::ostream& os) {
    os << "partial";
    throw std::runtime_error("boom");
  }));
  CHECK(limoe::io::read_file(path) == "second");
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir / "sub")) files += e.is_regular_file();
  CHECK(files == 1);
  CHECK_THROWS_WITH(limoe::io::read_file((dir / "missing.bin").string()), Catch::Contains("missing.bin"));
}

TEST_CASE("progress prints counts, rate and the final line", "[io]") {
  std::ostringstream os;
  {
    limoe::io::Progress p("train", 10, &os, 0.0);
    for (int i = 1; i <= 10; ++i) p.update(i, "loss 0.5");
    p.finish("done");
  }
  const std::string s = os.str();
  CHECK(s.find("train 10/10 (100%)") != std::string::npos);
  CHECK(s.find("/s") != std::string::npos);
  CHECK(s.find("| done") != std::string::npos);
  CHECK(limoe::io::Progress::format_duration(125) == "2 min 05 s");
  CHECK(limoe::io::Progress::format_duration(3725) == "1 h 02 min");
}

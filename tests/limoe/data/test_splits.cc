// Label-efficient splits: every k-th scan, and their files read back.
#include <filesystem>
#include <fstream>

#include "limoe/data/splits.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
std::vector<std::string> make_ids(int n) {
  std::vector<std::string> ids;
  for (int i = 0; i < n; ++i) ids.push_back("00/" + std::to_string(1000 + i));
  return ids;
}
}  // namespace

TEST_CASE("uniform splits take every k-th scan", "[data][splits]") {
  auto ids = make_ids(250);
  CHECK(limoe::data::uniform_split(ids, 100).size() == 250);
  CHECK(limoe::data::uniform_split(ids, 25).size() == 63);   // k = 4: 0, 4, ..., 248
  CHECK(limoe::data::uniform_split(ids, 10).size() == 25);
  auto one = limoe::data::uniform_split(ids, 1);            // k = 100: 0, 100, 200
  REQUIRE(one.size() == 3);
  CHECK(one[1] == "00/1100");
  CHECK(limoe::data::uniform_split(make_ids(5), 1).size() == 1);  // never empty
  CHECK(limoe::data::uniform_split({}, 1).empty());
  CHECK_THROWS(limoe::data::uniform_split(ids, 0));
  CHECK_THROWS(limoe::data::uniform_split(ids, 150));
}

TEST_CASE("split files round-trip and reject bad files", "[data][splits][errors]") {
  auto dir = limoe::test::scratch_dir("splits");
  auto ids = make_ids(40);
  auto paths = limoe::data::write_standard_splits(dir.string(), ids);
  REQUIRE(paths.size() == 5);
  CHECK(limoe::data::read_split_file(paths[2]) == limoe::data::uniform_split(ids, 10));
  CHECK(limoe::data::read_split_file(paths[4]) == ids);

  CHECK_THROWS_WITH(limoe::data::read_split_file((dir / "nope.txt").string()), Catch::Contains("nope.txt"));
  std::ofstream(dir / "bad.txt") << "00/1\n00/2\n";
  CHECK_THROWS_WITH(limoe::data::read_split_file((dir / "bad.txt").string()), Catch::Contains("header"));
  std::ofstream(dir / "empty.txt") << "# limoe split percent=1 of 0 scans\n";
  CHECK_THROWS_WITH(limoe::data::read_split_file((dir / "empty.txt").string()), Catch::Contains("no scans"));
}

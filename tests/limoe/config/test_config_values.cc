// Config values that nlohmann accepts but that are wrong for the reader: duplicate keys, numbers
// that overflow a double (1e999), floats where integers are expected, integers outside their
// type; each error names the file and the key path (docs/reliability.md section 4).
#include <fstream>

#include "limoe/config/config.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace cfg = limoe::config;

namespace {
std::string write_config_file(const std::string& name, const std::string& text) {
  const auto dir = limoe::test::scratch_dir("config_values");
  const auto p = dir / name;
  std::ofstream(p) << text;
  return p.string();
}
}  // namespace

TEST_CASE("a key given twice is refused naming the file and its path", "[config][reliability]") {
  const std::string p = write_config_file("dup.json", R"({"train": {"batch_size": 2, "lr": [1, {"a": 1, "a": 2}]}})");
  CHECK_THROWS_WITH(cfg::load_config(p), Catch::Contains(p) && Catch::Contains("train.lr[1].a") &&
                                             Catch::Contains("given twice"));
  const std::string top = write_config_file("dup_top.json", "{\"x\": 1,\n \"x\": 1}");
  CHECK_THROWS_WITH(cfg::load_config(top), Catch::Contains(": x: the key \"x\" is given twice"));
  // The same key in different objects is fine.
  CHECK_NOTHROW(cfg::load_config(write_config_file("nodup.json", R"({"a": {"k": 1}, "b": {"k": 2}, "c": [{"k": 1}, {"k": 2}]})")));
}

TEST_CASE("a number too large for a double is refused naming its key", "[config][reliability]") {
  const std::string p = write_config_file("inf.json", R"({"optimizer": {"lr": 1e999}})");
  CHECK_THROWS_WITH(cfg::load_config(p), Catch::Contains(p) && Catch::Contains("optimizer.lr: the number 1e999") &&
                                             !Catch::Contains("json.exception"));
  cfg::Json j = cfg::Json::object();
  CHECK_THROWS_WITH(cfg::apply_override(j, "optimizer.lr=1e999"), Catch::Contains("--set optimizer.lr=1e999"));
  // Syntax errors still give the line, without nlohmann's tag.
  const std::string bad = write_config_file("syntax.json", "{\n \"x\": 1,\n \"y\": \n}");
  CHECK_THROWS_WITH(cfg::load_config(bad), Catch::Contains("line 4") && !Catch::Contains("[json.exception"));
}

TEST_CASE("integers: no float, no overflow, no sign for unsigned; each names the key", "[config][reliability]") {
  const cfg::Json j = cfg::Json::parse(
      R"({"batch_size": 2.5, "steps": 1e4, "workers": 99999999999, "seed": -1, "big": 1e30, "list": [1, 2.5],
          "ok": 7, "huge": 18446744073709551615, "lr": 0.5})");
  cfg::ConfigObject o(j, "train", "c.json");
  CHECK_THROWS_WITH(o.get<int64_t>("batch_size", 1), Catch::Contains("c.json: train.batch_size: expected an integer, got 2.5"));
  CHECK(o.get<int64_t>("steps", 0) == 10000);  // an integral float is an integer
  CHECK_THROWS_WITH(o.get<int>("workers", 0), Catch::Contains("train.workers: the integer 99999999999 is outside"));
  CHECK(o.get<int64_t>("workers", 0) == 99999999999);
  CHECK_THROWS_WITH(o.get<uint64_t>("seed", 0), Catch::Contains("train.seed: expected a non-negative integer"));
  CHECK_THROWS_WITH(o.get<int64_t>("big", 0), Catch::Contains("train.big: the integer 1e+30 is outside"));
  CHECK_THROWS_WITH(o.get<std::vector<int64_t>>("list", {}), Catch::Contains("train.list: element [1]: expected an integer"));
  CHECK_THROWS_WITH(o.get<int64_t>("huge", 0), Catch::Contains("train.huge"));
  CHECK(o.get<uint64_t>("huge", 0) == 18446744073709551615ull);
  CHECK(o.get<int>("ok", 0) == 7);
  CHECK(o.get<double>("lr", 0.0) == 0.5);
  CHECK(o.get<float>("ok", 0.0f) == 7.0f);
}

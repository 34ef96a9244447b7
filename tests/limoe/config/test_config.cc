// Config composition (_base_, overrides, _delete_) and strict typed reading.
#include <fstream>

#include "limoe/config/config.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
void write(const std::filesystem::path& p, const std::string& text) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream(p) << text;
}
}  // namespace

TEST_CASE("_base_ files merge depth-first, the file on top, overrides last", "[config]") {
  auto dir = limoe::test::scratch_dir("config");
  write(dir / "_base_/model.json", R"({"model": {"name": "minkunet34", "width": 1.0, "blocks": [2, 3]}})");
  write(dir / "_base_/schedule.json", R"({"_base_": "model.json", "lr": 0.01, "model": {"width": 0.5}})");
  write(dir / "_base_/data.json", R"({"data": {"root": "a", "aug": {"flip": true, "scale": [0.95, 1.05]}}})");
  write(dir / "top.json", R"({"_base_": ["_base_/schedule.json", "_base_/data.json"],
                             "model": {"blocks": [1]}, "data": {"aug": {"_delete_": true, "flip": false}}})");
  auto cfg = limoe::config::resolve_config((dir / "top.json").string(), {"lr=0.001", "data.root=/x/y", "model.new.k=[1,2]"});
  CHECK(cfg["model"]["name"] == "minkunet34");
  CHECK(cfg["model"]["width"] == 0.5);                   // schedule.json beats model.json
  CHECK(cfg["model"]["blocks"] == nlohmann::json({1}));  // arrays replace
  CHECK(cfg["lr"] == 0.001);                             // --set beats the file
  CHECK(cfg["data"]["root"] == "/x/y");                  // not JSON -> string
  CHECK(cfg["data"]["aug"] == nlohmann::json({{"flip", false}}));  // _delete_ replaced the object
  CHECK(cfg["model"]["new"]["k"] == nlohmann::json({1, 2}));
  CHECK_FALSE(cfg.contains("_base_"));
}

TEST_CASE("config errors name the file and the problem", "[config][errors]") {
  auto dir = limoe::test::scratch_dir("config_err");
  write(dir / "a.json", R"({"_base_": "b.json"})");
  write(dir / "b.json", R"({"_base_": "a.json"})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "a.json").string()), Catch::Contains("cycle"));
  write(dir / "bad.json", "{\n \"x\": 1,\n \"y\": \n}");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "bad.json").string()),
                    Catch::Contains("bad.json") && Catch::Contains("line 4"));
  write(dir / "missing_base.json", R"({"_base_": "nope.json"})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "missing_base.json").string()),
                    Catch::Contains("nope.json") && Catch::Contains("not found"));
  nlohmann::json cfg;
  CHECK_THROWS_WITH(limoe::config::apply_override(cfg, "novalue"), Catch::Contains("key.path=value"));
}

TEST_CASE("ConfigObject reads typed values and rejects unknown keys by JSON path", "[config][errors]") {
  nlohmann::json j = nlohmann::json::parse(R"({"model": {"width": 0.25, "widht": 3, "name": "frnet"}, "steps": "ten"})");
  limoe::config::ConfigObject root(j, "", "cfg.json");
  auto model = root.object("model");
  CHECK(model.require<double>("width") == 0.25);
  CHECK(model.get<std::string>("name", "") == "frnet");
  CHECK(model.get<int>("blocks", 7) == 7);
  CHECK_THROWS_WITH(model.finish(), Catch::Contains("cfg.json: model.widht: unknown key"));
  CHECK_THROWS_WITH(root.require<int>("steps"), Catch::Contains("steps: expected an integer"));
  CHECK_THROWS_WITH(root.require<int>("epochs"), Catch::Contains("epochs: missing required key"));
}

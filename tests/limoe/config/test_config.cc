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

TEST_CASE("a nested _base_ takes a subtree of another file as the base of one object", "[config]") {
  auto dir = limoe::test::scratch_dir("config_nested");
  write(dir / "_base_/net.json", R"({"model": {"backbone": {"type": "frnet", "width": 1.0, "blocks": [2, 2]}}, "lr": 9})");
  write(dir / "_base_/tiny.json", R"({"_base_": "net.json", "model": {"backbone": {"width": 0.25}}})");
  write(dir / "_base_/init.json", R"({"path": "a.ckpt", "map": {"backbone.": "backbone."}})");
  write(dir / "top.json", R"({"_base_": "_base_/net.json",
                             "nets": {"range": {"backbone": {"_base_": "_base_/tiny.json#model.backbone", "blocks": [1]},
                                                "init_from": {"_base_": ["_base_/init.json"], "path": "b.ckpt"}}},
                             "model": {"backbone": {"_base_": "_base_/tiny.json#model.backbone", "width": 0.5}}})");
  const auto cfg = limoe::config::load_config((dir / "top.json").string());
  // The subtree of tiny.json (net.json under it) is the base; the object's own keys on top.
  CHECK(cfg["nets"]["range"]["backbone"] == nlohmann::json({{"type", "frnet"}, {"width", 0.25}, {"blocks", {1}}}));
  CHECK(cfg["nets"]["range"]["init_from"] == nlohmann::json({{"path", "b.ckpt"}, {"map", {{"backbone.", "backbone."}}}}));
  // Only the selected subtree comes in: tiny.json's "lr" stays out of "nets".
  CHECK_FALSE(cfg["nets"]["range"]["backbone"].contains("lr"));
  // A nested object with a base merges onto the top-level base like any other key.
  CHECK(cfg["model"]["backbone"]["width"] == 0.5);
  CHECK(cfg["lr"] == 9);
  CHECK(cfg.dump().find("_base_") == std::string::npos);
  // "_delete_" beside a nested base drops what the file's own bases put there, not the nested base.
  write(dir / "replace.json", R"({"_base_": "_base_/net.json",
                                 "model": {"backbone": {"_delete_": true, "_base_": "_base_/init.json", "path": "c"}}})");
  CHECK(limoe::config::load_config((dir / "replace.json").string())["model"]["backbone"] ==
        nlohmann::json({{"path", "c"}, {"map", {{"backbone.", "backbone."}}}}));

  write(dir / "bad_path.json", R"({"a": {"_base_": "_base_/net.json#model.head"}})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "bad_path.json").string()),
                    Catch::Contains("bad_path.json") && Catch::Contains("a.\"_base_\"") && Catch::Contains("model.head"));
  write(dir / "not_object.json", R"({"a": {"_base_": "_base_/net.json#lr"}})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "not_object.json").string()),
                    Catch::Contains("not_object.json") && Catch::Contains("not a JSON object"));
  write(dir / "loop.json", R"({"a": {"_base_": "loop.json#a"}})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "loop.json").string()), Catch::Contains("cycle"));
  write(dir / "bad_type.json", R"({"a": {"_base_": 3}})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "bad_type.json").string()),
                    Catch::Contains("bad_type.json") && Catch::Contains("must be a string or a list"));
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

// A `_base_` cycle of any length, a file its own base, and a cycle through another spelling of a
// path are one clear error naming the files, not a recursion until the stack overflows (the
// cases fuzz/fuzz_config starts from; docs/reliability.md section 8).
TEST_CASE("_base_ cycles are an error naming the files, however they are spelled", "[config][errors][reliability]") {
  const auto dir = limoe::test::scratch_dir("config_base_cycle");
  const std::string d = std::filesystem::weakly_canonical(dir).string() + "/";
  write(dir / "self.json", R"({"_base_": ["self.json"], "x": 1})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "self.json").string()),
                    Catch::Equals(d + "self.json: \"_base_\" cycle: " + d + "self.json -> " + d +
                                  "self.json (a config cannot be its own base)"));
  write(dir / "one.json", R"({"_base_": "sub/two.json"})");
  write(dir / "sub/two.json", R"({"_base_": ["../three.json"]})");
  write(dir / "three.json", R"({"_base_": "./sub/../one.json"})");
  CHECK_THROWS_WITH(limoe::config::resolve_config((dir / "one.json").string(), {}),
                    Catch::StartsWith(d + "one.json: \"_base_\" cycle: " + d + "one.json -> " + d + "sub/two.json -> " + d +
                                      "three.json -> " + d + "one.json"));
  // Entered from outside, the chain starts where the cycle does.
  write(dir / "outside.json", R"({"_base_": "three.json"})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "outside.json").string()),
                    Catch::StartsWith(d + "three.json: \"_base_\" cycle: " + d + "three.json -> " + d + "one.json -> " + d +
                                      "sub/two.json -> " + d + "three.json"));
  // A diamond (two bases sharing a base) is no cycle.
  write(dir / "d_top.json", R"({"_base_": ["d_left.json", "d_right.json"]})");
  write(dir / "d_left.json", R"({"_base_": "d_root.json", "l": 1})");
  write(dir / "d_right.json", R"({"_base_": "d_root.json", "r": 2})");
  write(dir / "d_root.json", R"({"root": 3})");
  CHECK(limoe::config::load_config((dir / "d_top.json").string()) == nlohmann::json({{"root", 3}, {"l", 1}, {"r", 2}}));
}

TEST_CASE("a config nested deeper than any real one is refused before it is merged", "[config][errors][reliability]") {
  const auto dir = limoe::test::scratch_dir("config_deep");
  const int depth = 100000;  // merge_into / _delete_ stripping recursed once per level: a stack overflow
  std::string text;
  for (int i = 0; i < depth; ++i) text += "{\"a\": ";
  text += "1" + std::string(depth, '}');
  write(dir / "deep.json", text);
  write(dir / "top.json", R"({"_base_": "deep.json", "a": {"b": 2}})");
  CHECK_THROWS_WITH(limoe::config::load_config((dir / "top.json").string()),
                    Catch::Contains((dir / "deep.json").string()) && Catch::Contains("nested more than 100 levels deep"));
  std::string ok;
  for (int i = 0; i < 99; ++i) ok += "{\"a\": ";
  write(dir / "ok.json", ok + "[1]" + std::string(99, '}'));
  CHECK(limoe::config::load_config((dir / "ok.json").string()).is_object());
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

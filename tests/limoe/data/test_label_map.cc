// Label maps: the shipped JSON maps against the upstream YAML tables, lookups, and bad maps.
#include <ATen/ATen.h>

#include "limoe/data/label_map.h"
#include "tests/limoe/data/reader_test_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using Catch::Contains;
using limoe::data::LabelMap;

TEST_CASE("semantickitti map equals semantic-kitti.yaml learning_map in the mmdet3d convention",
          "[data][label_map]") {
  const auto yaml = limoe::test::fixture("semantic-kitti-api/config/semantic-kitti.yaml");
  const auto learning = limoe::test::yaml_block(yaml, "learning_map");
  const auto names = limoe::test::yaml_block(yaml, "labels");
  const auto inv = limoe::test::yaml_block(yaml, "learning_map_inv");
  const LabelMap m = LabelMap::load("semantickitti");
  REQUIRE(m.num_classes() == 19);
  REQUIRE(m.ignore_index() == 19);
  REQUIRE(m.raw_to_train.size() == names.size());  // all 34 raw ids are known
  for (const auto& [raw, train] : learning) {
    const int64_t yaml_train = std::stoll(train);
    INFO("raw id " << raw);
    CHECK(m.raw_to_train.at(raw) == (yaml_train == 0 ? 19 : yaml_train - 1));
  }
  // Moving classes are not in learning_map (the -all config keeps them apart); they fold into
  // their static class here: 252 moving-car -> car, 254 moving-person -> person, ...
  CHECK(m.raw_to_train.at(252) == m.class_index("car"));
  CHECK(m.raw_to_train.at(254) == m.class_index("person"));
  CHECK(m.raw_to_train.at(258) == m.class_index("truck"));
  for (int64_t c = 0; c < 19; ++c) CHECK(m.class_names[c] == names.at(std::stoll(inv.at(c + 1))));
  for (const auto& [raw, name] : names) CHECK(m.raw_names.at(raw) == name);
}

TEST_CASE("nuscenes map equals Robo3D nuscenes.yaml learning_map minus one (0 -> 16)", "[data][label_map]") {
  const auto yaml = limoe::test::fixture("robo3d/create/nuscenes_c/incomplete_echo/nuscenes.yaml");
  const auto learning = limoe::test::yaml_block(yaml, "learning_map");
  const auto names16 = limoe::test::yaml_block(yaml, "labels_16");
  const auto names32 = limoe::test::yaml_block(yaml, "labels");
  const LabelMap m = LabelMap::load("nuscenes");
  REQUIRE(m.num_classes() == 16);
  REQUIRE(learning.size() == 32);
  REQUIRE(m.raw_to_train.size() == 32);
  for (const auto& [raw, train] : learning) {
    const int64_t robo = std::stoll(train);
    INFO("lidarseg index " << raw);
    CHECK(m.raw_to_train.at(raw) == (robo == 0 ? 16 : robo - 1));
    CHECK(m.raw_names.at(raw) == names32.at(raw));
  }
  for (int64_t c = 0; c < 16; ++c) CHECK(m.class_names[c] == names16.at(c + 1));
}

TEST_CASE("LabelMap::map converts raw ids and names the source and id of unknown ones", "[data][label_map]") {
  const LabelMap m = LabelMap::load("semantickitti");
  const at::Tensor raw = at::tensor({0, 10, 252, 40, 60, 99, 81}, at::kInt);
  const at::Tensor train = m.map(raw, "x.label");
  CHECK(train.scalar_type() == at::kLong);
  CHECK(at::equal(train, at::tensor({19, 0, 0, 8, 8, 19, 18}, at::kLong)));
  CHECK(m.map(at::zeros({0}, at::kLong), "empty").numel() == 0);
  CHECK_THROWS_WITH(m.map(at::tensor({10, 7, 7}, at::kLong), "seq/000001.label"),
                    Contains("seq/000001.label") && Contains("unknown raw label id 7") && Contains("index 1") &&
                        Contains("2 points") && Contains("semantickitti"));
  CHECK_THROWS_WITH(m.map(at::tensor({1.5}, at::kFloat), "f"), Contains("integer dtype"));

  const LabelMap lenient = LabelMap::from_json_text(
      R"({"name": "t", "classes": ["a", "b"], "map": {"3": 1, "5": "a", "9": "ignore"}, "unknown": "ignore"})", "t.json");
  CHECK(at::equal(lenient.map(at::tensor({3, 5, 9, 4, 1000000000}, at::kLong), "s"),
                  at::tensor({1, 0, 2, 2, 2}, at::kLong)));
}

TEST_CASE("LabelMap::load finds maps by name or path and rejects malformed ones", "[data][label_map]") {
  for (const char* name : {"semantickitti", "nuscenes", "synthetic"}) {
    INFO(name);
    const LabelMap m = LabelMap::load(name);
    CHECK(m.name == name);
    CHECK(m.num_classes() > 0);
  }
  const auto by_path = LabelMap::load(limoe::test::source_path("configs/label_maps/nuscenes.json").string());
  CHECK(by_path.num_classes() == 16);
  CHECK_THROWS_WITH(LabelMap::load("no_such_map"), Contains("no_such_map") && Contains("not found"));
  CHECK_THROWS_WITH(LabelMap::load("/nonexistent/map.json"), Contains("/nonexistent/map.json") && Contains("not found"));

  auto bad = [](const std::string& text) { return LabelMap::from_json_text(text, "bad.json"); };
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": ["a"], "map": {"0": 0})"), Contains("bad.json") && Contains("malformed JSON"));
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": ["a"], "map": {"0": 0}, "colour": 1})"), Contains("unknown key 'colour'"));
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": ["a"], "map": {"0": 2}})"), Contains("map.0 = 2 is outside"));
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": ["a"], "map": {"-1": 0}})"), Contains("'-1' is not a non-negative"));
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": ["a", "a"], "map": {"0": 0}})"), Contains("listed twice"));
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": ["a"], "map": {"0": "b"}})"), Contains("unknown class 'b'"));
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": [], "map": {"0": 0}})"), Contains("'classes'"));
  CHECK_THROWS_WITH(bad(R"({"name": "x", "classes": ["a"], "map": {"0": 0}, "unknown": "drop"})"), Contains("'unknown'"));
}

// The label maps of the datasets the paper also evaluates on (SemanticPOSS, SemanticSTF, SynLiDAR,
// ScribbleKITTI, RELLIS-3D): a hand-made scan of raw ids per map against hand-written train ids,
// ignore handling, unknown ids, and the inverse (train -> raw, io::inverse_label_map) against each
// yaml's learning_map_inv.
#include <ATen/ATen.h>

#include <vector>

#include "limoe/data/label_map.h"
#include "limoe/io/prediction_files.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using Catch::Contains;
using limoe::data::LabelMap;

namespace {

std::vector<int64_t> map_scan(const LabelMap& m, const std::vector<int64_t>& raw) {
  const at::Tensor t = m.map(at::tensor(raw, at::kLong), "hand.label");
  return std::vector<int64_t>(t.data_ptr<int64_t>(), t.data_ptr<int64_t>() + t.numel());
}

}  // namespace

TEST_CASE("semanticposs: 13 classes, person/sign kinds fold, 0/1/18-20 ignored", "[data][label_map]") {
  const LabelMap m = LabelMap::load("semanticposs");
  REQUIRE(m.num_classes() == 13);
  CHECK(map_scan(m, {0, 4, 5, 6, 10, 11, 12, 21, 22, 18, 1, 16}) ==
        std::vector<int64_t>{13, 0, 0, 1, 5, 5, 5, 11, 12, 13, 13, 9});
  // learning_map_inv of semantic-poss.yaml (train id + 1 there).
  CHECK(limoe::io::inverse_label_map(m) == std::vector<int64_t>{4, 6, 7, 8, 9, 10, 13, 14, 15, 16, 17, 21, 22, 0});
  CHECK_THROWS_WITH(map_scan(m, {4, 2}), Contains("hand.label") && Contains("2"));
}

TEST_CASE("semanticstf: raw 1..19 are the SemanticKITTI classes, 0 and 20 (invalid) ignored", "[data][label_map]") {
  const LabelMap m = LabelMap::load("semanticstf");
  REQUIRE(m.num_classes() == 19);
  CHECK(m.class_names[0] == "car");
  CHECK(m.class_names[18] == "traffic-sign");
  CHECK(map_scan(m, {0, 1, 9, 19, 20, 13, 5}) == std::vector<int64_t>{19, 0, 8, 18, 19, 12, 4});
  std::vector<int64_t> inv(20, 0);  // ignore -> 0 (the smallest raw id mapped to ignore)
  for (int64_t c = 0; c < 19; ++c) inv[static_cast<size_t>(c)] = c + 1;
  CHECK(limoe::io::inverse_label_map(m) == inv);
  CHECK_THROWS_WITH(map_scan(m, {21}), Contains("hand.label") && Contains("21"));
}

TEST_CASE("synlidar: 32 raw classes onto the 19 SemanticKITTI classes", "[data][label_map]") {
  const LabelMap m = LabelMap::load("synlidar");
  REQUIRE(m.num_classes() == 19);
  REQUIRE(m.raw_to_train.size() == 33);
  // pick-up and truck -> truck; bus and other-vehicle -> other-vehicle; female/male/kid/group ->
  // person; traffic-cone, garbage-can, other-object -> ignore.
  CHECK(map_scan(m, {0, 1, 2, 3, 4, 7, 12, 15, 23, 24, 25, 27, 32, 10, 9}) ==
        std::vector<int64_t>{19, 0, 3, 3, 4, 4, 5, 5, 18, 17, 19, 19, 19, 9, 10});
  // reverse_label_name_mapping of the SynLiDAR mapping yaml, in class order.
  CHECK(limoe::io::inverse_label_map(m) == std::vector<int64_t>{1, 5, 6, 3, 7, 12, 16, 17, 8, 10, 9, 11, 18, 26, 20, 21, 22, 24, 23, 0});
  CHECK_THROWS_WITH(map_scan(m, {33}), Contains("33"));
}

TEST_CASE("scribblekitti: the SemanticKITTI ids, moving classes folded, 0 (no scribble) ignored", "[data][label_map]") {
  const LabelMap m = LabelMap::load("scribblekitti");
  REQUIRE(m.num_classes() == 19);
  CHECK(map_scan(m, {0, 10, 252, 13, 20, 60, 99, 81}) == std::vector<int64_t>{19, 0, 0, 4, 4, 8, 19, 18});
  CHECK(limoe::io::inverse_label_map(m) == std::vector<int64_t>{10, 11, 15, 18, 20, 30, 31, 32, 40, 44, 48, 49, 50,
                                                                   51, 70, 71, 72, 80, 81, 0});
  CHECK_THROWS_WITH(map_scan(m, {12}), Contains("12"));
}

TEST_CASE("rellis3d: 14 classes; void, dirt, sky, object, asphalt, building ignored", "[data][label_map]") {
  const LabelMap m = LabelMap::load("rellis3d");
  REQUIRE(m.num_classes() == 14);
  CHECK(map_scan(m, {0, 1, 3, 7, 34, 19, 12, 9, 10, 4}) == std::vector<int64_t>{14, 14, 0, 14, 13, 8, 14, 14, 14, 1});
  CHECK(limoe::io::inverse_label_map(m) == std::vector<int64_t>{3, 4, 5, 6, 8, 15, 17, 18, 19, 23, 27, 31, 33, 34, 0});
  CHECK_THROWS_WITH(map_scan(m, {2}), Contains("hand.label"));
}

TEST_CASE("the inverse names the map when a class has no raw id", "[data][label_map]") {
  const LabelMap m = LabelMap::from_json_text(R"({"name": "t", "classes": ["a", "b"], "map": {"0": "a", "5": "ignore"}})",
                                              "t.json");
  CHECK_THROWS_WITH(limoe::io::inverse_label_map(m), Contains("'t'") && Contains("'b' has no raw id"));
}

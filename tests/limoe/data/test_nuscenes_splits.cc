// Built-in nuScenes scene splits (configs/splits/nuscenes/*.txt) and SLidR's label fractions:
// list sizes and disjointness as the devkit / SLidR define them, hand-computed fraction indices, and
// a hand-written nuScenes root whose scene names are chosen to fall into given splits.
#include <ATen/ATen.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "limoe/data/fraction_splits.h"
#include "limoe/data/nuscenes_splits.h"
#include "tests/limoe/data/reader_test_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using Catch::Contains;
namespace fs = std::filesystem;
using limoe::data::nuscenes_split_scenes;

namespace {

std::set<std::string> as_set(const std::vector<std::string>& v) { return {v.begin(), v.end()}; }

size_t common(const std::vector<std::string>& a, const std::vector<std::string>& b) {
  const auto sb = as_set(b);
  return static_cast<size_t>(std::count_if(a.begin(), a.end(), [&](const std::string& s) { return sb.count(s) > 0; }));
}

// A v1.0-trainval folder with only scene.json and sample.json: scene i has name names[i] and
// samples "s<i>_<k>" for k < per_scene[i]; sample.json lists the scenes in reverse order.
fs::path write_scene_tables(const std::string& folder, const std::vector<std::string>& names,
                            const std::vector<int>& per_scene) {
  const fs::path root = limoe::test::scratch_dir(folder);
  fs::remove_all(root);
  fs::create_directories(root / "v1.0-trainval");
  std::string scenes = "[", samples = "[";
  for (size_t i = 0; i < names.size(); ++i)
    scenes += std::string(i ? "," : "") + "{\"token\": \"t" + std::to_string(i) + "\", \"name\": \"" + names[i] + "\"}";
  bool first = true;
  for (size_t j = names.size(); j-- > 0;)
    for (int k = 0; k < per_scene[j]; ++k) {
      samples += std::string(first ? "" : ",") + "{\"token\": \"s" + std::to_string(j) + "_" + std::to_string(k) +
                 "\", \"scene_token\": \"t" + std::to_string(j) + "\"}";
      first = false;
    }
  limoe::test::write_text(root / "v1.0-trainval" / "scene.json", scenes + "]");
  limoe::test::write_text(root / "v1.0-trainval" / "sample.json", samples + "]");
  return root;
}

}  // namespace

TEST_CASE("nuScenes split lists: devkit and SLidR sizes, disjoint, well-formed", "[data][splits][nuscenes]") {
  const auto train = nuscenes_split_scenes("train"), val = nuscenes_split_scenes("val"),
             test = nuscenes_split_scenes("test"), mini_train = nuscenes_split_scenes("mini_train"),
             mini_val = nuscenes_split_scenes("mini_val"), s_train = nuscenes_split_scenes("slidr_mini_train"),
             s_val = nuscenes_split_scenes("slidr_mini_val");
  CHECK(train.size() == 700);
  CHECK(val.size() == 150);
  CHECK(test.size() == 150);
  CHECK(mini_train.size() == 8);
  CHECK(mini_val.size() == 2);
  CHECK(s_train.size() == 600);
  CHECK(s_val.size() == 100);
  CHECK(common(train, val) == 0);
  CHECK(common(train, test) == 0);
  CHECK(common(val, test) == 0);
  CHECK(common(mini_train, mini_val) == 0);
  // SLidR: verifying (100) is a subset of train; parametrizing = train minus it.
  CHECK(common(s_val, train) == 100);
  CHECK(common(s_train, s_val) == 0);
  CHECK(as_set(s_train).size() + as_set(s_val).size() == as_set(train).size());
  // The mini scenes come from trainval.
  CHECK(common(mini_train, train) + common(mini_train, val) == 8);
  CHECK(common(mini_val, val) == 2);
  const std::regex name("scene-[0-9]{4}");
  for (const auto* list : {&train, &val, &test, &mini_train, &mini_val, &s_train, &s_val})
    for (const auto& s : *list) CHECK(std::regex_match(s, name));
  CHECK(as_set(train).size() + as_set(val).size() + as_set(test).size() == 1000);
  // Spot checks against the devkit lists: first and last of each.
  CHECK(train.front() == "scene-0001");
  CHECK(val.front() == "scene-0003");
  CHECK(test.front() == "scene-0077");
  CHECK(mini_val == std::vector<std::string>{"scene-0103", "scene-0916"});
}

TEST_CASE("unknown split names and malformed split lists are refused naming the file", "[data][splits][nuscenes]") {
  CHECK_THROWS_WITH(nuscenes_split_scenes("validation"), Contains("validation") && Contains("mini_val"));
  const fs::path dir = limoe::test::scratch_dir("bad_split_lists");
  fs::create_directories(dir);
  limoe::test::write_text(dir / "val.txt", "scene-0003\nscene-12\n");
  limoe::test::write_text(dir / "test.txt", "scene-0077\nscene-0077\n");
  ::setenv("LIMOE_SPLITS_DIR", dir.c_str(), 1);
  CHECK_THROWS_WITH(nuscenes_split_scenes("val"), Contains((dir / "val.txt").string() + ":2") && Contains("scene-12"));
  CHECK_THROWS_WITH(nuscenes_split_scenes("test"), Contains("test.txt:2") && Contains("twice"));
  ::unsetenv("LIMOE_SPLITS_DIR");
}

TEST_CASE("SLidR scene fraction keeps the k-th, 2k-th, ... scene (k = 100 / percent)", "[data][splits]") {
  std::vector<std::string> s700;
  for (int i = 0; i < 700; ++i) s700.push_back("a" + std::to_string(i));
  std::vector<std::string> one_pct;
  for (int i = 99; i < 700; i += 100) one_pct.push_back("a" + std::to_string(i));  // indices 99, 199, ..., 699
  CHECK(limoe::data::slidr_scene_fraction(s700, 1) == one_pct);
  const auto five = limoe::data::slidr_scene_fraction(s700, 5);  // k = 20
  REQUIRE(five.size() == 35);
  CHECK(five.front() == "a19");
  CHECK(five.back() == "a699");
  CHECK(limoe::data::slidr_scene_fraction(s700, 10).size() == 70);
  CHECK(limoe::data::slidr_scene_fraction(s700, 25).size() == 175);
  const std::vector<std::string> ten{"a", "b", "c", "d", "e", "f", "g", "h", "i", "j"};
  CHECK(limoe::data::slidr_scene_fraction(ten, 25) == std::vector<std::string>{"d", "h"});
  CHECK(limoe::data::slidr_scene_fraction(ten, 100) == ten);
  CHECK(limoe::data::slidr_scene_fraction(ten, 1) == std::vector<std::string>{"j"});  // at least one
  CHECK_THROWS_WITH(limoe::data::slidr_scene_fraction(ten, 0), Contains("(0, 100]"));
}

TEST_CASE("a nuScenes root whose scene names hit the lists: split members and fractions", "[data][splits][nuscenes]") {
  // scene-0008 train (SLidR verifying), scene-0003 val, scene-0001 train, scene-0061 train +
  // mini_train, scene-0103 val + mini_val, scene-0077 test, scene-9999 in no list.
  const std::vector<std::string> names{"scene-0008", "scene-0003", "scene-0001", "scene-0061",
                                       "scene-0103", "scene-0077", "scene-9999"};
  const fs::path root = write_scene_tables("nuscenes_split_root", names, {2, 2, 3, 1, 2, 2, 1});
  const std::string tables = (root / "v1.0-trainval").string();
  using limoe::data::nuscenes_samples_in_scenes;
  // sample.json order is scene 6, 5, ..., 0.
  CHECK(nuscenes_samples_in_scenes(tables, nuscenes_split_scenes("train")) ==
        std::vector<std::string>{"s3_0", "s2_0", "s2_1", "s2_2", "s0_0", "s0_1"});
  CHECK(nuscenes_samples_in_scenes(tables, nuscenes_split_scenes("val")) ==
        std::vector<std::string>{"s4_0", "s4_1", "s1_0", "s1_1"});
  CHECK(nuscenes_samples_in_scenes(tables, nuscenes_split_scenes("test")) == std::vector<std::string>{"s5_0", "s5_1"});
  CHECK(nuscenes_samples_in_scenes(tables, nuscenes_split_scenes("mini_train")) == std::vector<std::string>{"s3_0"});
  CHECK(nuscenes_samples_in_scenes(tables, nuscenes_split_scenes("mini_val")) == std::vector<std::string>{"s4_0", "s4_1"});
  CHECK(nuscenes_samples_in_scenes(tables, nuscenes_split_scenes("slidr_mini_val")) ==
        std::vector<std::string>{"s0_0", "s0_1"});

  limoe::data::DatasetSpec spec;
  spec.root = root.string();
  // train scenes in scene.json order: 0008, 0001, 0061. 50 %: k = 2 -> the 2nd (scene-0001).
  auto half = limoe::data::label_fraction(spec, "train", 50);
  CHECK(half.ids == std::vector<std::string>{"s2_0", "s2_1", "s2_2"});
  CHECK(half.total == 6);
  CHECK(half.scenes_kept == 1);
  CHECK(half.scenes_total == 3);
  // 34 %: k = 3 -> the 3rd (scene-0061).
  CHECK(limoe::data::label_fraction(spec, "train", 34).ids == std::vector<std::string>{"s3_0"});
  CHECK(limoe::data::label_fraction(spec, "train", 100).ids.size() == 6);
  // "all": every scene of scene.json (7), k = 4 -> the 4th (scene-0061).
  CHECK(limoe::data::label_fraction(spec, "all", 25).ids == std::vector<std::string>{"s3_0"});

  const fs::path other = write_scene_tables("nuscenes_split_none", {"scene-9998"}, {1});
  spec.root = other.string();
  CHECK_THROWS_WITH(limoe::data::label_fraction(spec, "val", 10), Contains("scene.json") && Contains("val"));
}

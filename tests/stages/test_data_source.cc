// DataSource subsets: the "split" key (built-in SemanticKITTI / nuScenes splits, SLidR's fractions),
// "split_file", "percent" and "max_scans" on a hand-written SemanticKITTI root whose scan ids are
// known, and the config errors naming data.<part>.<key>.
#include <ATen/ATen.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "stages/common/dataset_config.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using Catch::Contains;
namespace fs = std::filesystem;

namespace {

// sequences/<seq>/velodyne/<000000..n-1>.bin, two points each (x y z intensity float32).
fs::path write_kitti_root(const std::string& name, const std::vector<std::pair<std::string, int>>& seqs) {
  const fs::path root = limoe::test::scratch_dir(name);
  fs::remove_all(root);
  for (const auto& [seq, n] : seqs) {
    const fs::path dir = root / "sequences" / seq / "velodyne";
    fs::create_directories(dir);
    for (int i = 0; i < n; ++i) {
      char stem[16];
      std::snprintf(stem, sizeof stem, "%06d", i);
      const float pts[8] = {1.0f + i, 2.0f, 0.5f, 0.1f, -3.0f, 1.0f, 0.2f, 0.7f};
      std::ofstream(dir / (std::string(stem) + ".bin"), std::ios::binary)
          .write(reinterpret_cast<const char*>(pts), sizeof pts);
    }
  }
  return root;
}

limoe::stages::DataSourceConfig source_config(const fs::path& root, const std::string& extra) {
  const auto j = limoe::config::Json::parse("{\"root\": \"" + root.string() + "\", \"layout\": \"kitti\", " +
                                            "\"cameras\": [\"none\"], \"load_labels\": false" + extra + "}");
  return limoe::stages::DataSourceConfig::read(limoe::config::ConfigObject(j, "data.train", "cfg.json"));
}

std::vector<std::string> selected_ids(const limoe::stages::DataSource& s) {
  std::vector<std::string> out;
  for (int64_t i = 0; i < s.size(); ++i) out.push_back(s.id(i));
  return out;
}

}  // namespace

TEST_CASE("data.<part>.split selects the built-in SemanticKITTI splits and SLidR's fractions",
          "[stages][data][splits]") {
  // train 00 (4 scans), val 08 (2), test 11 (1).
  const fs::path root = write_kitti_root("data_source_kitti", {{"00", 4}, {"08", 2}, {"11", 1}});
  using limoe::stages::DataSource;
  CHECK(selected_ids(DataSource(source_config(root, ""))).size() == 7);
  CHECK(selected_ids(DataSource(source_config(root, ", \"split\": \"val\""))) ==
        std::vector<std::string>{"08/000000", "08/000001"});
  CHECK(selected_ids(DataSource(source_config(root, ", \"split\": \"test\""))) == std::vector<std::string>{"11/000000"});
  CHECK(selected_ids(DataSource(source_config(root, ", \"split\": \"train\""))) ==
        std::vector<std::string>{"00/000000", "00/000001", "00/000002", "00/000003"});
  // 50 % of train: k = 2 over the sorted ids, from the first (SLidR's sorted(files)[::k]).
  CHECK(selected_ids(DataSource(source_config(root, ", \"split\": \"train\", \"percent\": 50"))) ==
        std::vector<std::string>{"00/000000", "00/000002"});
  CHECK(selected_ids(DataSource(source_config(root, ", \"split\": \"train\", \"max_scans\": 1"))) ==
        std::vector<std::string>{"00/000000"});
  CHECK(selected_ids(DataSource(source_config(root, ", \"split\": \"all\""))).size() == 7);
}

TEST_CASE("data.<part>.split errors name the config key and the problem", "[stages][data][splits][errors]") {
  const fs::path root = write_kitti_root("data_source_kitti_errors", {{"00", 2}});
  using limoe::stages::DataSource;
  CHECK_THROWS_WITH(source_config(root, ", \"split\": \"validation\""),
                    Contains("cfg.json") && Contains("data.train.split") && Contains("'validation'"));
  CHECK_THROWS_WITH(source_config(root, ", \"split\": \"val\", \"split_file\": \"ids.txt\""),
                    Contains("data.train.split") && Contains("exclude each other"));
  // A nuScenes scene split on a SemanticKITTI root, and a split none of whose sequences is present.
  CHECK_THROWS_WITH(DataSource(source_config(root, ", \"split\": \"slidr_mini_train\"")),
                    Contains("data.train.split (slidr_mini_train)") && Contains("not a SemanticKITTI split"));
  CHECK_THROWS_WITH(DataSource(source_config(root, ", \"split\": \"val\"")),
                    Contains("data.train.split (val)") && Contains("no sequence of the val split"));
}

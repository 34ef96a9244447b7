// write_corrupted_nuscenes on a small synthetic nuScenes-layout dataset: each setting opens with the
// nuScenes reader, and its points, rings and labels equal the in-memory corruption of the same scan
// with the same seed; lidarseg files keep raw ids (corrupted points: the ignore id); the manifest.
#include <ATen/ATen.h>

#include <nlohmann/json.hpp>

#include <filesystem>

#include "limoe/corrupt/corrupt_dataset.h"
#include "limoe/corrupt/corrupt_nuscenes.h"
#include "limoe/corrupt/corruption_registry.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/io/atomic_file.h"
#include "tests/support/fixtures.h"
#include "tests/support/small_world.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;

namespace {

limoe::data::NuScenesDataset open_nuscenes(const fs::path& root) {
  limoe::data::NuScenesOptions o;
  o.root = root.string();
  o.label_map = "synthetic";
  o.cameras = {};
  o.load_images = false;
  return limoe::data::NuScenesDataset(o);
}

}  // namespace

TEST_CASE("nuScenes-C writer: every setting reads back as the in-memory corruption", "[corrupt][dataset][nuscenes]") {
  const fs::path dir = limoe::test::scratch_dir("corrupt_nuscenes");
  const fs::path in = dir / "in", out = dir / "out";
  limoe::test::SmallWorld("nuscenes-like", 4).cameras(1).write_nuscenes(in, 2);

  limoe::corrupt::CorruptOptions o;
  o.input_root = in.string();
  o.output_root = out.string();
  o.label_map = "synthetic";
  o.corruptions = {"beam_missing", "crosstalk", "cross_sensor"};  // incomplete echo needs nuScenes class names
  o.severities = {limoe::corrupt::Severity::kHeavy};
  o.benchmark = limoe::corrupt::Benchmark::kNuScenesC;
  o.num_rings = 32;
  o.threads = 2;
  // The generic entry point detects the layout (v1.0-* and no sequences/).
  const auto summary = limoe::corrupt::write_corrupted_dataset(o);
  REQUIRE(summary.settings.size() == 3);
  CHECK(summary.scans == 2);

  const auto input = open_nuscenes(in);
  auto labels = std::make_shared<const limoe::data::LabelMap>(input.label_map());
  const auto ctx = limoe::corrupt::CorruptionContext::nuscenes(labels);
  const int64_t ignore_raw = limoe::corrupt::ignore_raw_label(*labels);
  const nlohmann::json m = nlohmann::json::parse(limoe::io::read_file((out / "corruptions.json").string()));
  CHECK(m["layout"] == "nuscenes");
  CHECK(m["benchmark"] == "nuscenes-c");
  CHECK(m["settings"].size() == 3);
  for (const auto& s : summary.settings) {
    const fs::path root = limoe::corrupt::setting_root(out.string(), s.corruption, s.severity);
    const auto copy = open_nuscenes(root);
    REQUIRE(copy.size() == input.size());
    for (size_t i = 0; i < input.size(); ++i) {
      INFO(s.corruption << " scan " << i);
      const auto scan = input.get(i);
      const auto t = limoe::corrupt::apply_corruption_tracked(
          s.corruption, scan, s.severity, limoe::corrupt::scan_seed(o.seed, s.corruption, s.severity, input.id(i)), ctx);
      const auto back = copy.get(i);
      CHECK(copy.id(i) == input.id(i));
      CHECK(at::equal(back.points, t.scan.points));
      CHECK(at::equal(back.ring, t.scan.ring));
      CHECK(at::equal(back.labels, t.scan.labels));
      // Raw ids: untouched points keep theirs, moved ones carry the ignore id.
      const auto frame = copy.frame(i);
      const at::Tensor raw_out = limoe::data::read_uint8_labels(frame.lidarseg_path, back.num_points());
      const at::Tensor raw_in = limoe::data::read_uint8_labels(input.frame(i).lidarseg_path, scan.num_points());
      const at::Tensor expect = at::where(t.moved, at::full_like(raw_out, ignore_raw), raw_in.index_select(0, t.source));
      CHECK(at::equal(raw_out, expect));
      if (s.corruption == "crosstalk") CHECK(t.moved.sum().item<int64_t>() > 0);
      if (s.corruption != "crosstalk") CHECK(back.num_points() < scan.num_points());
    }
  }
  // Bad input: a key frame's LiDAR file truncated.
  const auto f = input.frame(0);
  fs::resize_file(f.lidar_path, fs::file_size(f.lidar_path) - 3);
  o.output_root = (dir / "out2").string();
  CHECK_THROWS_WITH(limoe::corrupt::write_corrupted_dataset(o), Catch::Contains(fs::path(f.lidar_path).filename().string()));
}

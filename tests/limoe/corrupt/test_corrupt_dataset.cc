// write_corrupted_dataset on a small SemanticKITTI layout made from the real fixture frames: the
// SemanticKITTI-C folder layout, raw labels kept or set to the ignore raw id, files read back equal
// to the in-memory corruption, progress and the manifest.
#include <ATen/ATen.h>

#include <filesystem>
#include <fstream>

#include "limoe/corrupt/corrupt_dataset.h"
#include "limoe/corrupt/corruption_registry.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/point_file.h"
#include "tests/limoe/corrupt/corrupt_test_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;
using namespace limoe::corrupt;  // NOLINT: test file

namespace {

// Copies frames 0 and 1 of the fixture, thinned to every 8th ring (keeps ring order), into
// <root>/sequences/08/{velodyne,labels}.
void make_small_kitti(const fs::path& root) {
  const fs::path src = limoe::test::fixture("squeezesegv3/sample_data/sequences/00/velodyne");
  for (const char* stem : {"000000", "000001"}) {
    const limoe::data::Scan s = limoe::data::read_kitti_scan((src / (std::string(stem) + ".bin")).string());
    const at::Tensor raw = limoe::data::read_semantic_kitti_labels((src / (std::string(stem) + ".label")).string(), s.num_points());
    const at::Tensor idx = at::arange(0, s.num_points(), 8, at::kLong);
    const at::Tensor pts = s.points.index_select(0, idx).contiguous();
    // Keep the instance bits in the input to check they are dropped on output (label & 0xFFFF).
    const at::Tensor lab = (raw.index_select(0, idx) | (int64_t(3) << 16)).to(at::kInt).contiguous();
    fs::create_directories(root / "sequences/08/velodyne");
    fs::create_directories(root / "sequences/08/labels");
    std::ofstream(root / "sequences/08/velodyne" / (std::string(stem) + ".bin"), std::ios::binary)
        .write(reinterpret_cast<const char*>(pts.data_ptr<float>()), pts.numel() * 4);
    std::ofstream(root / "sequences/08/labels" / (std::string(stem) + ".label"), std::ios::binary)
        .write(reinterpret_cast<const char*>(lab.data_ptr<int32_t>()), lab.numel() * 4);
  }
}

}  // namespace

TEST_CASE("write_corrupted_dataset writes SemanticKITTI-C folders that read back as corrupted", "[corrupt][dataset]") {
  const fs::path dir = limoe::test::scratch_dir("corrupt_dataset");
  const fs::path in = dir / "in", out = dir / "out";
  make_small_kitti(in);
  CorruptOptions o;
  o.input_root = in.string();
  o.output_root = out.string();
  o.corruptions = {"crosstalk", "beam_missing", "wet_ground"};
  o.severities = {Severity::kHeavy};
  o.threads = 2;
  std::vector<int64_t> progress;
  o.progress = [&](const CorruptProgress& p) {
    progress.push_back(p.scans_done);
    CHECK(p.scans_total == 2);
  };
  const CorruptSummary summary = write_corrupted_dataset(o);
  CHECK(summary.scans == 2);
  CHECK(summary.ignore_raw_id == 0);  // "unlabeled" is the smallest raw id mapped to ignore
  CHECK(progress.size() == 2);
  REQUIRE(summary.settings.size() == 3);
  CHECK(fs::exists(out / "corruptions.json"));

  // Read back with the ordinary reader and compare with the in-memory corruption of the same scan.
  limoe::data::KittiOptions ko;
  ko.root = in.string();
  ko.sequences = {"08"};
  ko.cameras = {};
  const limoe::data::KittiDataset source(ko);
  const auto ctx = CorruptionContext::semantickitti(limoe::test::kitti_label_map());
  for (const auto& name : o.corruptions) {
    const fs::path root = setting_root(out.string(), name, Severity::kHeavy);
    CHECK(root == out / name / "heavy");
    limoe::data::KittiOptions ro = ko;
    ro.root = root.string();
    const limoe::data::KittiDataset corrupted(ro);
    REQUIRE(corrupted.size() == 2);
    for (size_t i = 0; i < 2; ++i) {
      const limoe::data::Scan scan = source.get(i);
      const TrackedScan expect =
          apply_corruption_tracked(name, scan, Severity::kHeavy, scan_seed(o.seed, name, Severity::kHeavy, scan.id), ctx);
      const limoe::data::Scan back = corrupted.get(i);
      CHECK(back.id == scan.id);
      CHECK(limoe::test::same_bits(back.points, expect.scan.points));
      CHECK(at::equal(back.labels, expect.scan.labels));
      // Raw ids: untouched points keep theirs (instance bits dropped), corrupted ones are 0.
      const at::Tensor raw_out = limoe::data::read_semantic_kitti_labels(
          (root / "sequences/08/labels" / (scan.id.substr(3) + ".label")).string(), back.num_points());
      const at::Tensor raw_in = limoe::data::read_semantic_kitti_labels(
          (in / "sequences/08/labels" / (scan.id.substr(3) + ".label")).string(), scan.num_points());
      const at::Tensor expect_raw = at::where(expect.moved, at::zeros_like(expect.source), raw_in.index_select(0, expect.source));
      CHECK(at::equal(raw_out, expect_raw));
      std::ifstream f(root / "sequences/08/labels" / (scan.id.substr(3) + ".label"), std::ios::binary);
      uint32_t first = 0;
      f.read(reinterpret_cast<char*>(&first), 4);
      CHECK((first >> 16) == 0u);
    }
  }
  const SettingSummary& ct = summary.settings[0];
  CHECK(ct.corruption == "crosstalk");
  CHECK(ct.points_out == ct.points_in);
  CHECK(ct.points_relabelled > 0);
  CHECK(summary.settings[1].points_out < summary.settings[1].points_in);
  // No temporary files left behind.
  for (const auto& e : fs::recursive_directory_iterator(out))
    CHECK(e.path().string().find(".tmp") == std::string::npos);

  // Errors name the problem.
  CorruptOptions bad = o;
  bad.corruptions = {"rain"};
  CHECK_THROWS_WITH(write_corrupted_dataset(bad), Catch::Contains("rain"));
  bad = o;
  bad.input_root = (dir / "missing").string();
  CHECK_THROWS_WITH(write_corrupted_dataset(bad), Catch::Contains("missing"));
  fs::remove_all(dir);
}

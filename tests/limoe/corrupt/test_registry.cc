// The registry: names and order, every setting on the real scan gives a valid scan whose moved
// points are ignore and whose other points come unchanged from the input; determinism per seed.
#include <ATen/ATen.h>

#include "limoe/corrupt/corruption_registry.h"
#include "tests/limoe/corrupt/corrupt_test_support.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using namespace limoe::corrupt;  // NOLINT: test file

TEST_CASE("corruption names, severities and lookups", "[corrupt][registry]") {
  CHECK(corruption_names() == std::vector<std::string>{"fog", "wet_ground", "snow", "motion_blur", "beam_missing",
                                                       "crosstalk", "incomplete_echo", "cross_sensor"});
  CHECK_THROWS_WITH(find_corruption("rain"), Catch::Contains("rain") && Catch::Contains("wet_ground"));
  CHECK(parse_severity("Moderate") == Severity::kModerate);
  CHECK(parse_severity("3") == Severity::kHeavy);
  CHECK_THROWS_WITH(parse_severity("extreme"), Catch::Contains("extreme"));
  CHECK(severity_name(Severity::kLight) == "light");
  CHECK(parse_benchmark("nuScenes-C") == Benchmark::kNuScenesC);
  CHECK(describe_setting("fog", Severity::kModerate, Benchmark::kSemanticKittiC) == "beta=0.05");
}

TEST_CASE("every setting on the real scan: valid, ignore on moved points, deterministic per seed", "[corrupt][registry]") {
  const auto ctx = limoe::test::kitti_context(true);
  const limoe::data::Scan scan = limoe::test::real_kitti_scan(8);
  const int64_t ignore = ctx.label_map->ignore_index();
  for (const std::string& name : corruption_names()) {
    for (Severity sev : all_severities()) {
      INFO(name << " " << severity_name(sev));
      const TrackedScan a = apply_corruption_tracked(name, scan, sev, 77, ctx);
      REQUIRE_NOTHROW(limoe::data::validate_scan(a.scan, ctx.label_map->num_classes()));
      REQUIRE(a.source.size(0) == a.scan.num_points());
      CHECK(a.scan.num_points() <= scan.num_points());
      CHECK(a.scan.has_ring());
      const at::Tensor moved = a.moved;
      const at::Tensor src = a.source;
      if (a.scan.num_points() > 0) {
        CHECK((src.min().item<int64_t>() >= 0 && src.max().item<int64_t>() < scan.num_points()));
        // Moved points are ignore; the others keep the label of their source point.
        CHECK((a.scan.labels.masked_select(moved) == ignore).all().item<bool>());
        const at::Tensor kept = ~moved;
        CHECK(at::equal(a.scan.labels.masked_select(kept), scan.labels.index_select(0, src).masked_select(kept)));
        CHECK(at::equal(a.scan.ring, scan.ring.index_select(0, src)));
      }
      // Same seed, same bits.
      const TrackedScan b = apply_corruption_tracked(name, scan, sev, 77, ctx);
      CHECK(limoe::test::same_bits(a.scan.points, b.scan.points));
      CHECK(limoe::test::same_bits(a.scan.labels, b.scan.labels));
      // Different seed: the random corruptions change (wet ground and cross-sensor are deterministic).
      if (name != "wet_ground" && name != "cross_sensor") {
        const TrackedScan c = apply_corruption_tracked(name, scan, sev, 78, ctx);
        CHECK_FALSE(limoe::test::same_bits(a.scan.points, c.scan.points));
      }
      // apply_corruption returns the same scan.
      CHECK(limoe::test::same_bits(apply_corruption(name, scan, sev, 77, ctx).points, a.scan.points));
    }
  }
}

TEST_CASE("corruptions reject bad input naming the problem", "[corrupt][registry]") {
  const auto ctx = limoe::test::kitti_context();
  limoe::data::Scan unlabeled = limoe::test::real_kitti_scan(50);
  unlabeled.labels = at::Tensor();
  for (const char* name : {"wet_ground", "snow", "incomplete_echo"})
    CHECK_THROWS_WITH(apply_corruption(name, unlabeled, Severity::kLight, 1, ctx), Catch::Contains("needs labels"));
  // Label-free corruptions work on unlabeled scans.
  CHECK(apply_corruption("beam_missing", unlabeled, Severity::kLight, 1, ctx).num_points() > 0);
  limoe::data::Scan bad = unlabeled;
  bad.points = at::zeros({5, 3}, at::kFloat);
  CHECK_THROWS_WITH(apply_corruption("fog", bad, Severity::kLight, 1, ctx), Catch::Contains("[N, 4]"));
  auto no_map = ctx;
  no_map.label_map.reset();
  CHECK_THROWS_WITH(apply_corruption("crosstalk", limoe::test::real_kitti_scan(50), Severity::kLight, 1, no_map),
                    Catch::Contains("label map"));
}

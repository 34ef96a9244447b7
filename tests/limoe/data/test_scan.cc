// Scan validation and batch collation against hand-built scans.
#include <ATen/ATen.h>

#include "limoe/data/scan.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

limoe::data::Scan make_scan(int64_t n, int64_t label_value, const std::string& source) {
  limoe::data::Scan s;
  s.points = at::arange(n * 4, at::kFloat).reshape({n, 4});
  s.labels = at::full({n}, label_value, at::kLong);
  s.ring = at::arange(n, at::kLong);
  s.source = source;
  return s;
}

}  // namespace

TEST_CASE("collate concatenates points and tags each with its scan", "[data][scan]") {
  std::vector<limoe::data::Scan> scans{make_scan(3, 1, "a"), make_scan(0, 2, "b"), make_scan(2, 5, "c")};
  auto batch = limoe::data::collate(scans);
  REQUIRE(batch.size() == 3);
  REQUIRE(batch.offsets == std::vector<int64_t>{0, 3, 3, 5});
  REQUIRE(batch.points.sizes() == at::IntArrayRef({5, 4}));
  CHECK(at::equal(batch.batch_index, at::tensor({0, 0, 0, 2, 2}, at::kLong)));
  CHECK(at::equal(batch.labels, at::tensor({1, 1, 1, 5, 5}, at::kLong)));
  CHECK(batch.points[3][0].item<float>() == 0.0f);  // first point of scan "c"
  CHECK(batch.points[2][3].item<float>() == 11.0f);
}

TEST_CASE("collate drops labels when any scan is unlabeled", "[data][scan]") {
  auto a = make_scan(2, 1, "a");
  auto b = make_scan(2, 1, "b");
  b.labels = at::Tensor();
  auto batch = limoe::data::collate({a, b});
  CHECK_FALSE(batch.labels.defined());
  CHECK(batch.ring.defined());
  CHECK(limoe::data::collate({}).num_points() == 0);
}

TEST_CASE("validate_scan names the scan and the problem", "[data][scan][errors]") {
  auto s = make_scan(4, 3, "seq/000001.bin");
  REQUIRE_NOTHROW(limoe::data::validate_scan(s, 19));

  auto nan = s;
  nan.points = s.points.clone();
  nan.points[2][1] = std::nanf("");
  CHECK_THROWS_WITH(limoe::data::validate_scan(nan, 19),
                    Catch::Contains("seq/000001.bin") && Catch::Contains("point 2"));

  auto short_labels = s;
  short_labels.labels = at::zeros({3}, at::kLong);
  CHECK_THROWS_WITH(limoe::data::validate_scan(short_labels, 19),
                    Catch::Contains("label count 3 != point count 4"));

  auto out_of_range = s;
  out_of_range.labels = at::full({4}, 25, at::kLong);
  CHECK_THROWS_WITH(limoe::data::validate_scan(out_of_range, 19), Catch::Contains("[0, 19]"));

  auto bad_shape = s;
  bad_shape.points = at::zeros({4, 3});
  CHECK_THROWS_WITH(limoe::data::validate_scan(bad_shape, 19), Catch::Contains("[N, 4]"));
}

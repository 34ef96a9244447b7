// limoe::build_kernel_map against a brute-force neighbour search (every output against every
// input), reverse() against the transposed build, errors, determinism.
#include <ATen/ATen.h>

#include <array>
#include <set>
#include <tuple>

#include "ops/kernel_map.h"
#include "ops/voxelize.h"
#include "tests/ops/op_test_utils.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using limoe::ops::KernelMap;

int64_t floor_div(int64_t a, int64_t b) {
  return a >= 0 ? a / b : -((-a + b - 1) / b);
}

// Random unique coords in [-lo, hi)^3 over `batches` scans, sorted like voxelize output.
struct Pair {
  int64_t k, out, in;
  bool operator<(const Pair& o) const {
    return std::tie(k, out, in) < std::tie(o.k, o.out, o.in);
  }
  bool operator==(const Pair& o) const { return k == o.k && out == o.out && in == o.in; }
};

// Brute force straight from docs/architecture.md §5: for each output, offset and input, test the rule.
std::vector<Pair> brute_force(const at::Tensor& in, const at::Tensor& out, int64_t K, int64_t s,
                              int64_t d, bool transposed) {
  auto ia = in.accessor<int32_t, 2>();
  auto oa = out.accessor<int32_t, 2>();
  const int64_t c = K % 2 ? (K - 1) / 2 : 0;
  std::vector<Pair> pairs;
  for (int64_t k = 0; k < K * K * K; ++k) {
    const int64_t delta[3] = {(k / (K * K) - c) * d, ((k / K) % K - c) * d, (k % K - c) * d};
    for (int64_t o = 0; o < out.size(0); ++o)
      for (int64_t i = 0; i < in.size(0); ++i) {
        if (ia[i][0] != oa[o][0]) continue;
        bool hit = true;
        for (int a = 0; a < 3; ++a)
          hit = hit && (transposed ? s * ia[i][1 + a] + delta[a] == oa[o][1 + a]
                                   : ia[i][1 + a] == s * oa[o][1 + a] + delta[a]);
        if (hit) pairs.push_back({k, o, i});
      }
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

std::vector<Pair> map_pairs(const KernelMap& m) {
  std::vector<Pair> pairs;
  const int64_t* cnt = m.offset_counts.data_ptr<int64_t>();
  const int32_t* ii = m.in_index.data_ptr<int32_t>();
  const int32_t* oi = m.out_index.data_ptr<int32_t>();
  int64_t p = 0;
  for (int64_t k = 0; k < m.offset_counts.numel(); ++k)
    for (int64_t j = 0; j < cnt[k]; ++j, ++p) pairs.push_back({k, oi[p], ii[p]});
  return pairs;
}

at::Tensor reference_downsample(const at::Tensor& coords, int64_t s) {
  std::set<std::array<int64_t, 4>> u;
  auto a = coords.accessor<int32_t, 2>();
  for (int64_t r = 0; r < coords.size(0); ++r)
    u.insert({a[r][0], floor_div(a[r][1], s), floor_div(a[r][2], s), floor_div(a[r][3], s)});
  at::Tensor out = at::empty({static_cast<int64_t>(u.size()), 4}, at::kInt);
  int64_t r = 0;
  for (const auto& v : u) {
    for (int f = 0; f < 4; ++f) out[r][f] = static_cast<int32_t>(v[f]);
    ++r;
  }
  return out;
}

}  // namespace

TEST_CASE("kernel maps equal a brute-force neighbour search", "[ops][kernel_map]") {
  at::Tensor fine = limoe::test::random_voxel_coords(160, 2, 5, 5);
  for (int64_t K : {1, 2, 3, 5}) {
    for (int64_t s : {1, 2}) {
      for (int64_t d : {1, 2}) {
        for (bool transposed : {false, true}) {
          DYNAMIC_SECTION("K " << K << " stride " << s << " dilation " << d
                               << (transposed ? " transposed" : "")) {
            KernelMap m;
            at::Tensor in, out;
            if (!transposed) {
              in = fine;
              m = limoe::ops::build_kernel_map(fine, K, s, d, false, c10::nullopt);
              out = s == 1 ? fine : reference_downsample(fine, s);
              CHECK(at::equal(m.out_coords, out));
            } else {
              in = s == 1 ? fine : reference_downsample(fine, s);
              out = fine;
              m = limoe::ops::build_kernel_map(in, K, s, d, true,
                                               s == 1 ? c10::optional<at::Tensor>() : fine);
              CHECK(at::equal(m.out_coords, fine));
            }
            REQUIRE(m.offset_counts.numel() == K * K * K);
            CHECK(m.in_index.scalar_type() == at::kInt);
            // Within an offset, outputs ascend: the ordering sparse_conv3d_mapped relies on.
            const std::vector<Pair> got = map_pairs(m);
            const std::vector<Pair> want = brute_force(in, out, K, s, d, transposed);
            CHECK(std::is_sorted(got.begin(), got.end()));
            CHECK(got.size() == want.size());
            CHECK((got == want));
          }
        }
      }
    }
  }
}

TEST_CASE("kernel map with given out_coords and empty inputs", "[ops][kernel_map]") {
  at::Tensor in = limoe::test::random_voxel_coords(80, 1, 4, 4);
  at::Tensor out = limoe::test::random_voxel_coords(50, 1, 4, 4);
  KernelMap m = limoe::ops::build_kernel_map(in, 3, 1, 1, false, out);
  CHECK((map_pairs(m) == brute_force(in, out, 3, 1, 1, false)));
  CHECK(at::equal(m.out_coords, out));
  // Unsorted coordinates take the path without mirrored offsets; same pairs as brute force.
  at::Tensor shuffled = in.index_select(0, at::randperm(in.size(0)));
  for (int64_t K : {3, 2}) {
    KernelMap u = limoe::ops::build_kernel_map(shuffled, K, 1, 1, false, c10::nullopt);
    CHECK((map_pairs(u) == brute_force(shuffled, shuffled, K, 1, 1, false)));
  }
  KernelMap u2 = limoe::ops::build_kernel_map(shuffled, 2, 2, 1, false, c10::nullopt);
  CHECK((map_pairs(u2) == brute_force(shuffled, reference_downsample(shuffled, 2), 2, 2, 1, false)));
  at::Tensor none = at::empty({0, 4}, at::kInt);
  KernelMap e = limoe::ops::build_kernel_map(none, 3, 2, 1, false, c10::nullopt);
  CHECK(e.out_coords.size(0) == 0);
  CHECK(e.in_index.numel() == 0);
  CHECK(e.offset_counts.sum().item<int64_t>() == 0);
  KernelMap e2 = limoe::ops::build_kernel_map(in, 2, 2, 1, true, none);
  CHECK(e2.in_index.numel() == 0);
}

TEST_CASE("reverse() of a down map equals the transposed build", "[ops][kernel_map]") {
  at::Tensor fine = limoe::test::random_voxel_coords(3000, 3, 20, 20);
  for (int64_t K : {2, 3}) {
    DYNAMIC_SECTION("K " << K) {
      KernelMap down = limoe::ops::build_kernel_map(fine, K, 2, 1, false, c10::nullopt);
      KernelMap rev = limoe::ops::reverse(down, fine.size(0));
      KernelMap built = limoe::ops::build_kernel_map(down.out_coords, K, 2, 1, true, fine);
      CHECK(at::equal(rev.out_coords, fine));
      CHECK(at::equal(rev.in_coords, down.out_coords));
      CHECK(at::equal(rev.offset_counts, built.offset_counts));
      CHECK(at::equal(rev.in_index, built.in_index));
      CHECK(at::equal(rev.out_index, built.out_index));
      CHECK(rev.num_out() == fine.size(0));
      if (K == 2) {
        // K = 2, s = 2: each fine voxel has exactly one coarse parent.
        CHECK(down.in_index.numel() == fine.size(0));
      }
    }
  }
}

TEST_CASE("build_kernel_map rejects bad input, naming the argument", "[ops][kernel_map][errors]") {
  using limoe::ops::build_kernel_map;
  at::Tensor c = limoe::test::random_voxel_coords(20, 1, 3, 3);
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c.to(at::kLong), 3, 1, 1, false, c10::nullopt),
                                "coords", "Int");
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c.slice(1, 0, 3), 3, 1, 1, false, c10::nullopt),
                                "coords", "[*, 4]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c, 0, 1, 1, false, c10::nullopt), "kernel");
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c, 3, 0, 1, false, c10::nullopt), "stride");
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c, 3, -2, 1, false, c10::nullopt), "stride",
                                "-2");
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c, 3, 1, 0, false, c10::nullopt), "dilation");
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c, 2, 2, 1, true, c10::nullopt), "out_coords");
  at::Tensor big = c.clone();
  big[4][3] = 70000;
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(big, 3, 1, 1, false, c10::nullopt),
                                "coords row 4", "z = 70000", "outside [-65536, 65535]");
  at::Tensor neg_batch = c.clone();
  neg_batch[2][0] = -1;
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(neg_batch, 3, 1, 1, false, c10::nullopt),
                                "coords row 2", "batch = -1");
  at::Tensor dup = at::cat({c, c.slice(0, 5, 6)});
  const std::string rows = "rows 5 and " + std::to_string(c.size(0));
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(dup, 3, 1, 1, false, c10::nullopt), "coords",
                                "twice", rows.c_str());
  LIMOE_REQUIRE_THROWS_WITH_ALL(build_kernel_map(c, 3, 2, 1, true, big), "out_coords row 4");
}

TEST_CASE("kernel maps are bit-identical for 1 and 2 threads", "[ops][kernel_map][determinism]") {
  at::Tensor fine = limoe::test::random_voxel_coords(60000, 2, 60, 60);
  // (3, 1) submanifold; (2, 2) the parent path; (3, 2) downsample + lookups. The strided ones
  // sort ~15k output keys in two halves and merge them from both ends (sorted_keys).
  for (auto [K, s] : {std::pair<int64_t, int64_t>{3, 1}, {2, 2}, {3, 2}}) {
    auto run = [&] { return limoe::ops::build_kernel_map(fine, K, s, 1, false, c10::nullopt); };
    KernelMap a = limoe::test::with_threads(1, run);
    KernelMap b = limoe::test::with_threads(2, run);
    KernelMap c = limoe::test::with_threads(2, run);
    if (s == 2) {
      CHECK(a.out_coords.size(0) > 10000);
      CHECK(at::equal(a.out_coords, reference_downsample(fine, s)));
    }
    CHECK(limoe::test::bit_identical(a.out_coords, b.out_coords));
    CHECK(limoe::test::bit_identical(a.in_index, b.in_index));
    CHECK(limoe::test::bit_identical(a.out_index, b.out_index));
    CHECK(limoe::test::bit_identical(a.offset_counts, b.offset_counts));
    CHECK(limoe::test::bit_identical(b.in_index, c.in_index));
  }
}

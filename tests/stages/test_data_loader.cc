// Data loader: order independent of the worker count, per-epoch permutations, rank shards that
// tile the global batch, the prefetch bound, error propagation, starting mid-epoch.
#include <atomic>
#include <cmath>
#include <set>
#include <thread>

#include "stages/engine/data_loader.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using limoe::stages::BatchPlan;
using limoe::stages::DataLoader;
using limoe::stages::DataLoaderOptions;
using limoe::stages::TrainBatch;

// Item tensor: index and the first draw of its seed, so a batch reveals both order and seeding.
TrainBatch build(const BatchPlan& plan) {
  TrainBatch b;
  std::vector<double> v;
  for (const auto& it : plan.items) {
    auto rng = it.rng();
    v.push_back(static_cast<double>(it.index));
    v.push_back(rng.uniform());
  }
  b.tensors["v"] = torch::tensor(v, torch::kDouble);
  // Uneven work so workers finish out of order.
  if (plan.batch % 3 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(3));
  return b;
}

std::vector<torch::Tensor> run_epoch(DataLoaderOptions o, int64_t epoch, int64_t first = 0) {
  DataLoader dl(o, build);
  dl.start_epoch(epoch, first);
  std::vector<torch::Tensor> out;
  TrainBatch b;
  while (dl.next(b)) out.push_back(b.tensors["v"]);
  return out;
}

}  // namespace

TEST_CASE("Batches are the same with 0, 1 and 3 workers", "[stages][data_loader][determinism]") {
  DataLoaderOptions o;
  o.dataset_size = 50;
  o.batch_size = 4;
  o.seed = 9;
  o.num_workers = 0;
  const auto ref = run_epoch(o, 2);
  REQUIRE(ref.size() == 12);  // floor(50 / 4), remainder dropped
  for (int w : {1, 3}) {
    o.num_workers = w;
    o.prefetch = 2 * w;
    const auto got = run_epoch(o, 2);
    REQUIRE(got.size() == ref.size());
    for (size_t i = 0; i < ref.size(); ++i) CHECK(got[i].equal(ref[i]));
  }
  // Starting at batch 5 yields the tail of the full epoch (resume).
  const auto tail = run_epoch(o, 2, 5);
  REQUIRE(tail.size() == 7);
  for (size_t i = 0; i < tail.size(); ++i) CHECK(tail[i].equal(ref[5 + i]));
}

TEST_CASE("Epoch order is a seeded permutation, new each epoch", "[stages][data_loader]") {
  const auto e0 = limoe::stages::epoch_order(100, 1, 0, true);
  const auto e1 = limoe::stages::epoch_order(100, 1, 1, true);
  const auto e0b = limoe::stages::epoch_order(100, 1, 0, true);
  const auto other_seed = limoe::stages::epoch_order(100, 2, 0, true);
  CHECK(std::set<int64_t>(e0.begin(), e0.end()).size() == 100);
  CHECK(*std::min_element(e0.begin(), e0.end()) == 0);
  CHECK(*std::max_element(e0.begin(), e0.end()) == 99);
  CHECK(e0 == e0b);
  CHECK(e0 != e1);
  CHECK(e0 != other_seed);
  const auto plain = limoe::stages::epoch_order(5, 1, 3, false);
  CHECK(plain == std::vector<int64_t>{0, 1, 2, 3, 4});
  // The same item gets the same seed whatever batch or rank it lands in, and a new one next epoch.
  DataLoaderOptions o;
  o.dataset_size = 10;
  o.batch_size = 10;
  o.seed = 1;
  const auto p0 = limoe::stages::plan_batch(o, 0, 0);
  o.shuffle = false;
  const auto q0 = limoe::stages::plan_batch(o, 0, 0);
  const auto q1 = limoe::stages::plan_batch(o, 1, 0);
  for (const auto& it : p0.items) CHECK(q0.items[it.index].seed == it.seed);
  CHECK(q0.items[3].seed != q1.items[3].seed);
}

TEST_CASE("Rank shards of batch b tile the single-process batch of 2b", "[stages][data_loader][distributed]") {
  DataLoaderOptions one;
  one.dataset_size = 37;
  one.batch_size = 6;
  one.seed = 4;
  DataLoaderOptions r0 = one, r1 = one;
  r0.batch_size = r1.batch_size = 3;
  r0.world_size = r1.world_size = 2;
  r1.rank = 1;
  CHECK(limoe::stages::batches_per_epoch(one) == 6);
  CHECK(limoe::stages::batches_per_epoch(r0) == 6);
  for (int64_t k = 0; k < 6; ++k) {
    const auto full = limoe::stages::plan_batch(one, 1, k);
    const auto a = limoe::stages::plan_batch(r0, 1, k);
    const auto b = limoe::stages::plan_batch(r1, 1, k);
    for (int j = 0; j < 3; ++j) {
      CHECK(a.items[j].index == full.items[j].index);
      CHECK(a.items[j].seed == full.items[j].seed);
      CHECK(b.items[j].index == full.items[3 + j].index);
      CHECK(b.items[j].seed == full.items[3 + j].seed);
    }
  }
}

TEST_CASE("Prefetch is bounded and build errors reach the consumer", "[stages][data_loader][errors]") {
  DataLoaderOptions o;
  o.dataset_size = 40;
  o.batch_size = 2;
  o.num_workers = 3;
  o.prefetch = 3;
  std::atomic<int64_t> built{0};
  DataLoader dl(o, [&](const BatchPlan& p) {
    ++built;
    return build(p);
  });
  dl.start_epoch(0);
  TrainBatch b;
  REQUIRE(dl.next(b));
  std::this_thread::sleep_for(std::chrono::milliseconds(60));  // a slow consumer
  // Built ahead of the consumer: never more than the bound.
  CHECK(built.load() <= 1 + 3);
  CHECK(dl.max_ready() <= 3);
  while (dl.next(b)) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  CHECK(built.load() == 20);
  CHECK(dl.max_ready() <= 3);

  DataLoader failing(o, [](const BatchPlan& p) -> TrainBatch {
    if (p.batch == 4) throw std::runtime_error("scan 00/000017.bin: bad header");
    return build(p);
  });
  failing.start_epoch(0);
  for (int k = 0; k < 4; ++k) REQUIRE(failing.next(b));
  CHECK_THROWS_WITH(failing.next(b), Catch::Contains("batch 4 of epoch 0") && Catch::Contains("00/000017.bin: bad header"));
  // Destroying a loader mid-epoch joins its workers (no hang) — happens at scope exit.
  DataLoader unused(o, build);
  CHECK_THROWS_WITH(unused.next(b), Catch::Contains("before start_epoch"));
  unused.start_epoch(1);
  o.dataset_size = 3;
  o.batch_size = 2;
  o.world_size = 2;
  CHECK_THROWS_WITH(DataLoader(o, build), Catch::Contains("cannot fill one batch of 4"));
}

TEST_CASE("Rng: xoshiro256** seeded by SplitMix64, the published sequence", "[stages][rng]") {
  // Expected words from a pure-Python reimplementation of the published definition (the same
  // words as tests/limoe/random/test_xoshiro256.cc).
  limoe::stages::Rng r(42);
  CHECK(r.next_u64() == 0x15780b2e0c2ec716ull);
  CHECK(r.next_u64() == 0x6104d9866d113a7eull);
  CHECK(r.next_u64() == 0xae17533239e499a1ull);
  CHECK(r.next_u64() == 0xecb8ad4703b360a1ull);
}

TEST_CASE("Rng: saved state continues the stream; draws have the right moments", "[stages][rng]") {
  limoe::stages::Rng a(123);
  for (int i = 0; i < 10; ++i) a.next_u64();
  const auto saved = a.state();
  std::vector<uint64_t> next;
  for (int i = 0; i < 5; ++i) next.push_back(a.next_u64());
  limoe::stages::Rng b(999);
  b.set_state(saved);
  for (int i = 0; i < 5; ++i) CHECK(b.next_u64() == next[i]);
  CHECK_THROWS_WITH(b.set_state({0, 0, 0, 0}), Catch::Contains("all-zero"));

  limoe::stages::Rng r(7);
  const int n = 20000;
  double su = 0, sn = 0, sn2 = 0;
  std::vector<int> hist(7, 0);
  double umin = 1, umax = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    umin = std::min(umin, u), umax = std::max(umax, u);
    su += u;
    const double z = r.normal();
    sn += z, sn2 += z * z;
    ++hist[r.below(7)];
  }
  CHECK(umin >= 0.0);
  CHECK(umax < 1.0);
  CHECK(su / n == Approx(0.5).margin(5 * std::sqrt(1.0 / 12 / n)));
  CHECK(sn / n == Approx(0.0).margin(5 / std::sqrt(n)));
  CHECK(sn2 / n == Approx(1.0).margin(0.05));
  for (int c : hist) CHECK(std::abs(c - n / 7.0) < 5 * std::sqrt(n / 7.0));
  // Derived seeds: order of the inputs matters, and they differ from the parent.
  CHECK(limoe::stages::mix_seed(1, 2, 3) != limoe::stages::mix_seed(1, 3, 2));
  CHECK(limoe::stages::mix_seed(1, 2, 3) == limoe::stages::mix_seed(1, 2, 3));
  CHECK(limoe::stages::mix_seed(1, 0, 0) != limoe::stages::mix_seed(2, 0, 0));
}

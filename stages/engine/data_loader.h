// Batches built on worker threads with a bounded prefetch queue, in an order that depends only
// on (seed, epoch): batch k of an epoch is the same whatever the number of workers, and each
// rank of a distributed run takes its slice of every global batch. Not for: reading datasets
// (the task's make_batch does that) or collating scans (limoe/data/scan.h).
#pragma once

#include <torch/torch.h>

#include <any>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "limoe/data/scan.h"
#include "stages/engine/rng.h"

namespace limoe::stages {

// One item of a batch: its dataset index and the seed of everything random about it
// (mix_seed(data seed, epoch, index): the same item in the same epoch is always built alike).
struct ItemRef {
  int64_t index = 0;
  uint64_t seed = 0;
  Rng rng() const { return Rng(seed); }
};

// What make_batch gets: the items of this rank's share of global batch `batch` of `epoch`.
struct BatchPlan {
  int64_t epoch = 0;
  int64_t batch = 0;
  std::vector<ItemRef> items;
};

// What make_batch returns and the task's loss reads. Stages on scans fill `scans`; anything else
// goes to `tensors` (named) or `extra` (any copyable type, e.g. a shared_ptr to a struct).
struct TrainBatch {
  BatchPlan plan;
  data::Batch scans;
  std::map<std::string, torch::Tensor> tensors;
  std::any extra;
  int64_t size() const { return static_cast<int64_t>(plan.items.size()); }
};

struct DataLoaderOptions {
  int64_t dataset_size = 0;
  int64_t batch_size = 1;    // per rank
  int world_size = 1;
  int rank = 0;
  bool shuffle = true;
  uint64_t seed = 0;
  int num_workers = 2;       // 0: build on the calling thread
  int prefetch = 4;          // batches built ahead at most (>= 1)
};

// Order of the dataset for `epoch`: a seeded permutation (shuffle) or the identity.
std::vector<int64_t> epoch_order(int64_t dataset_size, uint64_t seed, int64_t epoch, bool shuffle);

// Global batches per epoch: floor(dataset_size / (batch_size * world_size)); the remainder is
// dropped so every rank runs the same number of steps. Throws when that is 0.
int64_t batches_per_epoch(const DataLoaderOptions& opts);

// The items of this rank in global batch `batch` of `epoch` (global batch = world_size * batch
// consecutive entries of the epoch order; rank r takes the r-th slice of batch_size).
BatchPlan plan_batch(const DataLoaderOptions& opts, int64_t epoch, int64_t batch);
// The same with the epoch order computed once by the caller.
BatchPlan plan_batch(const DataLoaderOptions& opts, int64_t epoch, int64_t batch, const std::vector<int64_t>& order);

class DataLoader {
 public:
  // build: called on worker threads, concurrently; it must be thread-safe and draw randomness
  // only from the plan's item seeds (never from torch's global generator). Runs under NoGradGuard.
  using BuildFn = std::function<TrainBatch(const BatchPlan&)>;

  DataLoader(DataLoaderOptions opts, BuildFn build);
  ~DataLoader();
  DataLoader(const DataLoader&) = delete;
  DataLoader& operator=(const DataLoader&) = delete;

  // Starts producing the batches [first_batch, batches_per_epoch) of `epoch`. Stops the previous
  // epoch's workers first.
  void start_epoch(int64_t epoch, int64_t first_batch = 0);
  // The next batch of the epoch in order, waiting for it if needed; false at the end of the
  // epoch. An exception thrown while building it is rethrown here (with the batch named).
  bool next(TrainBatch& out);
  void stop();

  const DataLoaderOptions& options() const { return opts_; }
  int64_t batches_per_epoch() const { return batches_; }
  // Most batches ever built and not yet handed out (for tests of the bound).
  int64_t max_ready() const { return max_ready_; }

 private:
  struct Slot {
    TrainBatch batch;
    std::exception_ptr error;
  };
  void worker_loop();
  Slot build_slot(int64_t batch) const;

  DataLoaderOptions opts_;
  BuildFn build_;
  int64_t batches_ = 0;
  int64_t epoch_ = 0;
  std::vector<int64_t> order_;
  int64_t next_build_ = 0;
  int64_t next_yield_ = 0;
  bool stopping_ = false;
  bool started_ = false;
  int64_t max_ready_ = 0;
  std::map<int64_t, Slot> ready_;
  std::mutex mutex_;
  std::condition_variable work_cv_, ready_cv_;
  std::vector<std::thread> workers_;
};

}  // namespace limoe::stages

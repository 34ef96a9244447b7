// DataLoader: workers claim batch numbers in order, but only within prefetch of the consumer,
// and park finished batches by number; the consumer takes them strictly in order.
#include "stages/engine/data_loader.h"

#include <stdexcept>

namespace limoe::stages {

std::vector<int64_t> epoch_order(int64_t dataset_size, uint64_t seed, int64_t epoch, bool shuffle) {
  if (!shuffle) {
    std::vector<int64_t> p(static_cast<size_t>(dataset_size));
    for (int64_t i = 0; i < dataset_size; ++i) p[i] = i;
    return p;
  }
  // A stream of its own (b = 1) so it never coincides with an item's seed (b = index + 2).
  Rng rng(mix_seed(seed, static_cast<uint64_t>(epoch), 1));
  return random_permutation(dataset_size, rng);
}

int64_t batches_per_epoch(const DataLoaderOptions& opts) {
  if (opts.batch_size <= 0) throw std::runtime_error("data loader: batch_size must be > 0");
  if (opts.world_size <= 0 || opts.rank < 0 || opts.rank >= opts.world_size)
    throw std::runtime_error("data loader: rank " + std::to_string(opts.rank) + " outside world of size " +
                             std::to_string(opts.world_size));
  const int64_t global = opts.batch_size * opts.world_size;
  const int64_t n = opts.dataset_size / global;
  if (n <= 0)
    throw std::runtime_error("data loader: " + std::to_string(opts.dataset_size) + " items cannot fill one batch of " +
                             std::to_string(global) + " (batch_size " + std::to_string(opts.batch_size) +
                             " x world_size " + std::to_string(opts.world_size) + ")");
  return n;
}

BatchPlan plan_batch(const DataLoaderOptions& opts, int64_t epoch, int64_t batch) {
  return plan_batch(opts, epoch, batch, epoch_order(opts.dataset_size, opts.seed, epoch, opts.shuffle));
}

BatchPlan plan_batch(const DataLoaderOptions& opts, int64_t epoch, int64_t batch, const std::vector<int64_t>& order) {
  const int64_t n = batches_per_epoch(opts);
  if (batch < 0 || batch >= n)
    throw std::runtime_error("data loader: batch " + std::to_string(batch) + " outside [0, " + std::to_string(n) + ")");
  if (static_cast<int64_t>(order.size()) != opts.dataset_size)
    throw std::runtime_error("data loader: epoch order has the wrong length");
  BatchPlan plan;
  plan.epoch = epoch;
  plan.batch = batch;
  const int64_t start = (batch * opts.world_size + opts.rank) * opts.batch_size;
  for (int64_t j = 0; j < opts.batch_size; ++j) {
    const int64_t index = order[start + j];
    plan.items.push_back({index, mix_seed(opts.seed, static_cast<uint64_t>(epoch), static_cast<uint64_t>(index) + 2)});
  }
  return plan;
}

DataLoader::DataLoader(DataLoaderOptions opts, BuildFn build) : opts_(opts), build_(std::move(build)) {
  if (!build_) throw std::runtime_error("data loader: no build function");
  if (opts_.num_workers < 0) throw std::runtime_error("data loader: num_workers must be >= 0");
  if (opts_.prefetch < 1) throw std::runtime_error("data loader: prefetch must be >= 1");
  batches_ = stages::batches_per_epoch(opts_);
}

DataLoader::~DataLoader() { stop(); }

void DataLoader::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  work_cv_.notify_all();
  for (auto& t : workers_) t.join();
  workers_.clear();
  ready_.clear();
  started_ = false;
}

DataLoader::Slot DataLoader::build_slot(int64_t batch) const {
  Slot slot;
  try {
    torch::NoGradGuard no_grad;
    const auto plan = plan_batch(opts_, epoch_, batch, order_);
    slot.batch = build_(plan);
    slot.batch.plan = plan;
  } catch (...) {
    slot.error = std::current_exception();
  }
  return slot;
}

void DataLoader::start_epoch(int64_t epoch, int64_t first_batch) {
  stop();
  if (first_batch < 0 || first_batch > batches_)
    throw std::runtime_error("data loader: first batch " + std::to_string(first_batch) + " outside [0, " +
                             std::to_string(batches_) + "]");
  epoch_ = epoch;
  order_ = epoch_order(opts_.dataset_size, opts_.seed, epoch, opts_.shuffle);
  next_build_ = next_yield_ = first_batch;
  stopping_ = false;
  started_ = true;
  for (int w = 0; w < opts_.num_workers; ++w) workers_.emplace_back([this] { worker_loop(); });
}

void DataLoader::worker_loop() {
  for (;;) {
    int64_t k;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      work_cv_.wait(lock, [&] {
        return stopping_ || next_build_ >= batches_ || next_build_ < next_yield_ + opts_.prefetch;
      });
      if (stopping_ || next_build_ >= batches_) return;
      k = next_build_++;
    }
    Slot slot = build_slot(k);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ready_[k] = std::move(slot);
      max_ready_ = std::max<int64_t>(max_ready_, static_cast<int64_t>(ready_.size()));
    }
    ready_cv_.notify_all();
  }
}

bool DataLoader::next(TrainBatch& out) {
  if (!started_) throw std::runtime_error("data loader: next() before start_epoch()");
  Slot slot;
  if (opts_.num_workers == 0) {
    if (next_yield_ >= batches_) return false;
    slot = build_slot(next_yield_);
    max_ready_ = std::max<int64_t>(max_ready_, 1);
  } else {
    std::unique_lock<std::mutex> lock(mutex_);
    if (next_yield_ >= batches_) return false;
    ready_cv_.wait(lock, [&] { return ready_.count(next_yield_) > 0; });
    auto it = ready_.find(next_yield_);
    slot = std::move(it->second);
    ready_.erase(it);
  }
  const int64_t k = next_yield_++;
  work_cv_.notify_all();
  if (slot.error) {
    try {
      std::rethrow_exception(slot.error);
    } catch (const std::exception& e) {
      throw std::runtime_error("data loader: building batch " + std::to_string(k) + " of epoch " +
                               std::to_string(epoch_) + " failed: " + e.what());
    }
  }
  out = std::move(slot.batch);
  return true;
}

}  // namespace limoe::stages

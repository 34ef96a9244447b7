// Distributed: a thin layer over c10d::ProcessGroupGloo. The c10d and gloo headers stay in this
// file (they are heavy and need libgloo-dev).
#include "stages/engine/distributed.h"

#include <torch/csrc/distributed/c10d/FileStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <chrono>
#include <cstdlib>
#include <stdexcept>

namespace limoe::stages {

struct Distributed::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
};

DistributedOptions DistributedOptions::from_env(DistributedOptions base) {
  auto get = [](const char* name) -> const char* { return std::getenv(name); };
  auto to_int = [](const char* name, const char* v) {
    try {
      size_t used = 0;
      const int x = std::stoi(v, &used);
      if (used != std::string(v).size()) throw std::invalid_argument("trailing characters");
      return x;
    } catch (const std::exception&) {
      throw std::runtime_error(std::string("environment variable ") + name + "=\"" + v + "\" is not an integer");
    }
  };
  if (const char* v = get("LIMOE_WORLD_SIZE")) base.world_size = to_int("LIMOE_WORLD_SIZE", v);
  if (const char* v = get("LIMOE_RANK")) base.rank = to_int("LIMOE_RANK", v);
  if (const char* v = get("LIMOE_MASTER_ADDR")) base.master_addr = v;
  if (const char* v = get("LIMOE_MASTER_PORT")) base.master_port = to_int("LIMOE_MASTER_PORT", v);
  return base;
}

DistributedOptions DistributedOptions::from_env() { return from_env(DistributedOptions()); }

Distributed::Distributed(const DistributedOptions& opts)
    : impl_(std::make_unique<Impl>()), rank_(opts.rank), world_(opts.world_size) {
  if (world_ < 1) throw std::runtime_error("distributed: world size must be >= 1, got " + std::to_string(world_));
  if (rank_ < 0 || rank_ >= world_)
    throw std::runtime_error("distributed: rank " + std::to_string(rank_) + " outside [0, " + std::to_string(world_) + ")");
  if (world_ == 1) return;
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(opts.timeout_s * 1000));
  const std::string where = opts.store_file.empty()
                                ? opts.master_addr + ":" + std::to_string(opts.master_port)
                                : "file store " + opts.store_file;
  try {
    if (opts.store_file.empty()) {
      if (opts.master_port <= 0 || opts.master_port > 65535)
        throw std::runtime_error("master port " + std::to_string(opts.master_port) + " out of range");
      c10d::TCPStoreOptions so;
      so.port = static_cast<uint16_t>(opts.master_port);
      so.isServer = rank_ == 0;
      so.numWorkers = static_cast<size_t>(world_);
      so.timeout = timeout;
      impl_->store = c10::make_intrusive<c10d::TCPStore>(opts.master_addr, so);
    } else {
      impl_->store = c10::make_intrusive<c10d::FileStore>(opts.store_file, world_);
      impl_->store->setTimeout(timeout);
    }
    auto pg_opts = c10d::ProcessGroupGloo::Options::create(timeout);
    // Loopback for a one-host run; the master address's interface otherwise.
    const std::string host = opts.store_file.empty() ? opts.master_addr : std::string("127.0.0.1");
    if (host == "127.0.0.1" || host == "localhost")
      pg_opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      pg_opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, rank_, world_, pg_opts);
  } catch (const c10::Error& e) {
    throw std::runtime_error("distributed: rank " + std::to_string(rank_) + " of " + std::to_string(world_) +
                             " cannot join through " + where + ": " + e.what_without_backtrace());
  } catch (const std::exception& e) {
    throw std::runtime_error("distributed: rank " + std::to_string(rank_) + " of " + std::to_string(world_) +
                             " cannot join through " + where + ": " + e.what());
  }
}

Distributed::~Distributed() = default;

void Distributed::broadcast(torch::Tensor& t, int root) {
  if (!active()) return;
  std::vector<at::Tensor> ts{t};
  c10d::BroadcastOptions o;
  o.rootRank = root;
  impl_->pg->broadcast(ts, o)->wait();
}

void Distributed::all_reduce_sum(torch::Tensor& t) {
  if (!active()) return;
  std::vector<at::Tensor> ts{t};
  impl_->pg->allreduce(ts)->wait();
}

void Distributed::barrier() {
  if (!active()) return;
  impl_->pg->barrier()->wait();
}

std::vector<torch::Tensor> Distributed::all_gather(const torch::Tensor& t) {
  if (!active()) return {t.clone()};
  auto input = t.contiguous().clone();
  std::vector<std::vector<at::Tensor>> outputs(1);
  for (int r = 0; r < world_; ++r) outputs[0].push_back(torch::empty_like(input));
  std::vector<at::Tensor> inputs{input};
  impl_->pg->allgather(outputs, inputs)->wait();
  return outputs[0];
}

void Distributed::broadcast_module(torch::nn::Module& module, int root) {
  if (!active()) return;
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> tensors;
  for (auto& p : module.parameters(true)) tensors.push_back(p);
  for (auto& b : module.buffers(true)) tensors.push_back(b);
  // One flat float64 message per dtype would be faster; per-tensor broadcasts keep every dtype
  // (int64 buffers such as BatchNorm's counter) exact and are a one-off at start.
  for (auto& t : tensors) {
    auto c = t.contiguous();
    broadcast(c, root);
    if (!c.is_same(t)) t.copy_(c);
  }
}

void Distributed::average_gradients(const std::vector<torch::Tensor>& params) {
  if (!active()) return;
  torch::NoGradGuard no_grad;
  if (params.empty()) return;
  // One message in the parameters' dtype (float64 when they mix, so nothing loses bits).
  auto dtype = params.front().scalar_type();
  for (const auto& p : params)
    if (p.scalar_type() != dtype) dtype = torch::kDouble;
  std::vector<torch::Tensor> flat;
  flat.reserve(params.size());
  for (const auto& p : params) {
    if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
    flat.push_back(p.grad().reshape({-1}).to(dtype));
  }
  auto buffer = torch::cat(flat);
  all_reduce_sum(buffer);
  buffer.div_(static_cast<double>(world_));
  int64_t offset = 0;
  for (const auto& p : params) {
    const int64_t n = p.numel();
    p.mutable_grad().copy_(buffer.narrow(0, offset, n).view_as(p.grad()));
    offset += n;
  }
}

std::vector<double> Distributed::average(const std::vector<double>& values) {
  if (!active() || values.empty()) return values;
  auto t = torch::tensor(values, torch::kDouble);
  all_reduce_sum(t);
  t.div_(static_cast<double>(world_));
  return std::vector<double>(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
}

std::shared_ptr<Distributed> init_distributed(const DistributedOptions& opts) {
  return std::make_shared<Distributed>(opts);
}

std::shared_ptr<Distributed> init_distributed(int world_size, int rank, const std::string& master_addr,
                                              int master_port) {
  DistributedOptions o;
  o.world_size = world_size;
  o.rank = rank;
  o.master_addr = master_addr;
  o.master_port = master_port;
  return init_distributed(o);
}

}  // namespace limoe::stages

// Data-parallel training across processes through c10d ProcessGroupGloo (TCPStore or FileStore):
// broadcast of the initial weights, gradient averaging, small collectives for logging.
// Not for: starting the processes (launcher.h) or splitting the data (data_loader.h).
#pragma once

#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

namespace limoe::stages {

struct DistributedOptions {
  int world_size = 1;
  int rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  std::string store_file;   // non-empty: rendezvous through a FileStore at this path instead of TCP
  double timeout_s = 300.0;

  // World size, rank, address and port from LIMOE_WORLD_SIZE, LIMOE_RANK, LIMOE_MASTER_ADDR,
  // LIMOE_MASTER_PORT (what launch_local_processes sets); fields without a variable keep `base`.
  static DistributedOptions from_env(DistributedOptions base);
  static DistributedOptions from_env();
};

// One process's membership of the group. world_size 1 is valid: every collective is then a no-op,
// so the trainer runs one code path.
class Distributed {
 public:
  explicit Distributed(const DistributedOptions& opts);
  ~Distributed();
  Distributed(const Distributed&) = delete;
  Distributed& operator=(const Distributed&) = delete;

  int rank() const { return rank_; }
  int world_size() const { return world_; }
  bool is_lead() const { return rank_ == 0; }
  bool active() const { return world_ > 1; }

  // Copies rank `root`'s parameters and buffers into every rank's module (same names required).
  void broadcast_module(torch::nn::Module& module, int root = 0);
  // Replaces each gradient by its mean over the ranks (one flat all-reduce). A parameter
  // without a gradient on this rank contributes zeros and receives the mean, so every rank
  // ends with the same set of gradients.
  void average_gradients(const std::vector<torch::Tensor>& params);
  // Mean of each value over the ranks (for logging losses).
  std::vector<double> average(const std::vector<double>& values);
  // In-place sum over the ranks.
  void all_reduce_sum(torch::Tensor& t);
  // Every rank's copy of `t` (same shape and dtype on all ranks), in rank order.
  std::vector<torch::Tensor> all_gather(const torch::Tensor& t);
  void broadcast(torch::Tensor& t, int root = 0);
  void barrier();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int rank_ = 0;
  int world_ = 1;
};

// Joins (world_size > 1) or fakes (world_size 1) a group; rank 0 hosts the TCPStore on
// master_port. Throws naming the address when the rendezvous fails or times out.
std::shared_ptr<Distributed> init_distributed(int world_size, int rank, const std::string& master_addr,
                                              int master_port);
std::shared_ptr<Distributed> init_distributed(const DistributedOptions& opts);

}  // namespace limoe::stages

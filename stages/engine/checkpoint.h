// Checkpoint files: one self-checking file (magic, length, checksum around a torch archive)
// holding model state, optimizer state, schedule, RNG states, step/epoch and the resolved config.
// Not for: loading weights into a different model layout (init_from.h does prefix maps).
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <array>
#include <string>
#include <utility>
#include <vector>

namespace limoe::stages {

using StateDict = std::vector<std::pair<std::string, torch::Tensor>>;

// Everything a run needs to continue exactly where it stopped. Plain data: the helpers below move
// it in and out of live modules and optimizers.
struct Checkpoint {
  int64_t step = 0;     // optimizer steps done
  int64_t epoch = 0;    // epoch of the next step
  std::string config;   // the resolved config, JSON text
  StateDict model;      // parameters then buffers, dotted names (detached CPU copies)
  std::string optimizer;              // serialized optimizer archive ("" = none)
  nlohmann::json scheduler = nlohmann::json::object();  // schedule facts (type, total_steps, max_lrs)
  std::vector<torch::Tensor> torch_rng;  // [K] uint8 default-CPU-generator state, one per rank
  std::array<uint64_t, 4> rng_state{};   // our Rng (stages/engine/rng.h)
  uint64_t data_seed = 0;                // seed of the data order and augmentation
  nlohmann::json extra = nlohmann::json::object();  // stage-specific facts
};

// Writes atomically (temporary file + rename): a reader sees the old file or the new one.
// Layout: "LIMOECKP" | u32 version | u32 0 | u64 payload bytes | u64 FNV-1a of payload | payload.
void save_checkpoint(const std::string& path, const Checkpoint& ckpt);

// Throws std::runtime_error naming `path` when the file is missing, not a checkpoint, truncated,
// corrupt (checksum), or lacks a field.
Checkpoint load_checkpoint(const std::string& path);

// True when the file starts with the checkpoint magic (cheap: reads 8 bytes).
bool is_checkpoint_file(const std::string& path);

// Parameters then buffers of `module`, detached and cloned (safe to keep while training on).
StateDict module_state(const torch::nn::Module& module);

// Copies `state` into `module`: every parameter and buffer must be present with its shape and no
// extra key may exist; otherwise throws naming `source` and the keys.
void load_module_state(torch::nn::Module& module, const StateDict& state, const std::string& source);

// The optimizer's state (moments, step counts) as bytes for Checkpoint::optimizer, and back.
// Loading needs an optimizer built with the same groups in the same order; a mismatch throws
// naming `source`.
std::string optimizer_state(torch::optim::Optimizer& optimizer);
void load_optimizer_state(torch::optim::Optimizer& optimizer, const std::string& bytes, const std::string& source);

// The state of torch's default CPU generator (dropout, randn), and restoring it.
torch::Tensor torch_rng_state();
void set_torch_rng_state(const torch::Tensor& state, const std::string& source);

}  // namespace limoe::stages

// A tiny regression task and helpers that exercise the training engine without a real backbone.
// Not for: testing stages or backbones (those have their own fixtures).
#pragma once

#include <torch/torch.h>

#include <filesystem>
#include <string>
#include <vector>

#include "stages/engine/trainer.h"

namespace limoe::test {

// y = x·w* + 0.5 + noise, x ~ N(0, I4): every item is a pure function of its seed.
// Model: "backbone" Linear(4, 16) -> ReLU -> Dropout(p) -> "head" Linear(16, 1).
struct TinyNetImpl : torch::nn::Module {
  explicit TinyNetImpl(double dropout);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Linear backbone{nullptr}, head{nullptr};
  torch::nn::Dropout drop{nullptr};
};
TORCH_MODULE(TinyNet);

class TinyTask : public stages::Task {
 public:
  explicit TinyTask(int64_t items = 64, double dropout = 0.2) : items_(items), dropout_(dropout) {}
  std::shared_ptr<torch::nn::Module> build_model() override;
  int64_t dataset_size() const override { return items_; }
  stages::TrainBatch make_batch(const stages::BatchPlan& plan) const override;
  stages::LossDict compute_loss(torch::nn::Module& model, const stages::TrainBatch& batch) override;

  // One item (x [4], y [1]) built from its seed alone.
  static std::pair<torch::Tensor, torch::Tensor> make_item(uint64_t seed);
  TinyNet net{nullptr};

 private:
  int64_t items_;
  double dropout_;
};

// Run options for the tiny task in `dir`: no progress output, messages to a sink, stage "tiny".
stages::RunOptions quiet_tiny_run(const std::filesystem::path& dir);

// An engine config for the tiny task (all keys explicit so tests read like configs).
stages::EngineConfig tiny_engine_config(int64_t batch_size, int64_t epochs, int num_workers, uint64_t seed = 7);

}  // namespace limoe::test

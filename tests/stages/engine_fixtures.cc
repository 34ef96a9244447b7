// TinyTask: a seeded regression stream with dropout, small enough for many full runs per test.
#include "tests/stages/engine_fixtures.h"

#include <sstream>

namespace limoe::test {

TinyNetImpl::TinyNetImpl(double dropout) {
  backbone = register_module("backbone", torch::nn::Linear(4, 16));
  head = register_module("head", torch::nn::Linear(16, 1));
  drop = register_module("drop", torch::nn::Dropout(dropout));
}

torch::Tensor TinyNetImpl::forward(const torch::Tensor& x) { return head(drop(torch::relu(backbone(x)))); }

std::shared_ptr<torch::nn::Module> TinyTask::build_model() {
  net = TinyNet(dropout_);
  return net.ptr();
}

std::pair<torch::Tensor, torch::Tensor> TinyTask::make_item(uint64_t seed) {
  auto gen = stages::make_torch_generator(seed);
  auto x = torch::randn({4}, gen, torch::kFloat);
  const auto w = torch::tensor({1.0f, -2.0f, 0.5f, 3.0f});
  auto y = (x * w).sum().reshape({1}) + 0.5 + 0.01 * torch::randn({1}, gen, torch::kFloat);
  return {x, y};
}

stages::TrainBatch TinyTask::make_batch(const stages::BatchPlan& plan) const {
  std::vector<torch::Tensor> xs, ys;
  for (const auto& item : plan.items) {
    auto [x, y] = make_item(item.seed);
    xs.push_back(x);
    ys.push_back(y);
  }
  stages::TrainBatch b;
  b.tensors["x"] = torch::stack(xs);
  b.tensors["y"] = torch::stack(ys);
  return b;
}

stages::LossDict TinyTask::compute_loss(torch::nn::Module&, const stages::TrainBatch& batch) {
  auto pred = net->forward(batch.tensors.at("x"));
  auto mse = torch::mse_loss(pred, batch.tensors.at("y"));
  return {{"loss", mse}, {"mae", (pred - batch.tensors.at("y")).abs().mean().detach()}};
}

stages::EngineConfig tiny_engine_config(int64_t batch_size, int64_t epochs, int num_workers, uint64_t seed) {
  stages::EngineConfig c;
  c.train.batch_size = batch_size;
  c.train.epochs = epochs;
  c.train.num_workers = num_workers;
  c.train.prefetch = 3;
  c.train.seed = seed;
  c.train.log_every = 1;
  c.optimizer.lr = 0.01;
  c.optimizer.weight_decay = 0.01;
  c.optimizer.groups = {stages::ParamGroupConfig{"backbone.", std::nullopt, 0.1, std::nullopt}};
  c.scheduler = stages::SchedulerConfig{};
  return c;
}

stages::RunOptions quiet_tiny_run(const std::filesystem::path& dir) {
  stages::RunOptions o;
  o.work_dir = dir.string();
  o.progress = false;
  o.resolved_config = {{"stage", "tiny"}};
  static std::ostringstream sink;
  o.log_stream = &sink;
  return o;
}

}  // namespace limoe::test

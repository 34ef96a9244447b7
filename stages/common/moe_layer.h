// The mixture-of-experts layer of CML and SMS (docs/architecture.md section 7, paper eq. 5/6 and Alg. 1-2),
// plus the concat/add/average mixing strategies of the ablations. Not for: bringing expert outputs
// to the points (Range2Point, Voxel2Point, devoxelize) -- the caller aligns them first.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::config {
class ConfigObject;
}

namespace limoe::stages {

// How the aligned expert tensors are mixed. kMoE is LiMoE; the others are the ablations of the
// paper's mixing-strategy table.
enum class MixStrategy { kMoE, kConcat, kAdd, kAverage };

// "moe" | "concat" | "add" | "average"; anything else throws naming the value.
MixStrategy parse_mix_strategy(const std::string& name);
std::string to_string(MixStrategy strategy);

struct MoELayerOptions {
  MoELayerOptions(int64_t dim, int64_t num_experts) : dim_(dim), num_experts_(num_experts) {}
  // Reads the optional keys "strategy" (string), "noise" (bool), "noise_in_eval" (bool) of a
  // config object; unknown keys are left for the caller's finish().
  static MoELayerOptions from_config(config::ConfigObject& cfg, int64_t dim, int64_t num_experts);

  // D: channels of every expert tensor (features in CML, class logits in SMS).
  TORCH_ARG(int64_t, dim);
  // E: number of experts, 2 or 3 (any subset of range / voxel / point).
  TORCH_ARG(int64_t, num_experts);
  TORCH_ARG(MixStrategy, strategy) = MixStrategy::kMoE;
  // The noise module (zeta * eps * softplus(E Z_n)); false removes it altogether (w_noise is then
  // still registered so checkpoints keep one layout, but it never receives a gradient).
  TORCH_ARG(bool, noise) = true;
  // Keep the noise in eval mode too. false (default) is SMS's rule zeta = 1 in training, 0 in
  // eval; CML only ever runs the layer in training, where the noise is on either way.
  TORCH_ARG(bool, noise_in_eval) = false;
};

struct MoEOutput {
  torch::Tensor fused;  // [N, D] same dtype as the experts: sum_e gate_e * expert_e (or the mix)
  torch::Tensor gates;  // [N, E] softmax over experts; uniform 1/E for concat/add/average
};

// Parameters (strategy moe): fusion.weight [D, E*D], fusion.bias [D], w_gate [D, E], w_noise
// [D, E] (both zero-initialised, as the paper's listing). concat: fusion.* only. add/average: none.
class MoELayerImpl : public torch::nn::Module {
 public:
  explicit MoELayerImpl(const MoELayerOptions& options);

  // experts: E tensors, each [N, D] floating, same N, dtype and device, in the order the gates
  // columns report them (range, voxel, point by convention). Training mode draws eps ~ N(0, 1)
  // with one torch::randn_like of shape [N, E] from the global generator.
  MoEOutput forward(const std::vector<torch::Tensor>& experts);

  const MoELayerOptions& options() const { return options_; }
  // Undefined for strategies without them.
  torch::nn::Linear fusion{nullptr};
  torch::Tensor w_gate;
  torch::Tensor w_noise;

 private:
  void check_experts(const std::vector<torch::Tensor>& experts) const;

  MoELayerOptions options_;
};
TORCH_MODULE(MoELayer);

}  // namespace limoe::stages

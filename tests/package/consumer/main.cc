// A user's program against the installed package: builds a tiny MinkUNet-34 through the registry,
// runs it on a generated scan, calls an op through the public wrapper and prints what it got.
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <iostream>

#include <limoe/backbones/registry.h>
#include <limoe/limoe/data/scan.h>
#include <limoe/ops/ops.h>

int main() {
  torch::manual_seed(0);
  const nlohmann::json cfg = {{"type", "minkunet34"},
                              {"width", 0.25},
                              {"encoder_blocks", {1, 1, 1, 1}},
                              {"decoder_blocks", {1, 1, 1, 1}},
                              {"num_classes", 5},
                              {"voxel", {{"type", "cubic"}, {"size", {0.5, 0.5, 0.5}}}}};
  auto net = limoe::backbones::build_backbone(cfg, "consumer.backbone");
  net->eval();
  torch::NoGradGuard no_grad;
  const int64_t n = 500;
  const torch::Tensor xyz = torch::rand({n, 3}) * 20.0 - 10.0;
  limoe::backbones::BackboneInput in;
  in.points = torch::cat({xyz, torch::rand({n, 1})}, 1);
  in.batch_index = torch::zeros({n}, torch::kLong);
  const auto out = net->forward(in);
  const auto [coords, inverse] =
      limoe::ops::voxelize(xyz, torch::zeros({n}, torch::kLong), {0.5, 0.5, 0.5});
  std::cout << "ops " << limoe::ops::library_version() << "\n"
            << "net " << net->type_name() << " parameters " << limoe::backbones::count_parameters(*net)
            << "\n"
            << "logits " << out.logits.size(0) << "x" << out.logits.size(1) << " finite "
            << out.logits.isfinite().all().item<bool>() << "\n"
            << "voxels " << coords.size(0) << " inverse " << inverse.size(0) << "\n";
  return out.logits.size(0) == n && out.logits.size(1) == 5 && inverse.size(0) == n ? 0 : 1;
}

// SPVCNN (docs/architecture.md section 6, docs/upstream.md section 4): MinkUNet-34 plus a point branch fused
// by trilinear devoxelization and scatter-mean re-voxelization. Not for: the UNet itself (minkunet.h).
#pragma once

#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/linear.h>

#include "backbones/minkunet.h"

namespace limoe::backbones {

struct SPVCNNOptions {
  TORCH_ARG(MinkUNetOptions, unet) = MinkUNetOptions{};
  TORCH_ARG(double, dropout) = 0.3;  // on the voxel features after the middle re-voxelizations
  // "voxels": the point branch lives on the unique voxels (LiMoE's code); "points": on the raw points.
  TORCH_ARG(std::string, point_branch) = "voxels";
 public:

  // The MinkUNet keys plus "dropout" and "point_branch"; strict like MinkUNetOptions.
  static SPVCNNOptions from_json(const nlohmann::json& j, const std::string& json_path);
};

class SPVCNNImpl : public Backbone {
 public:
  explicit SPVCNNImpl(const SPVCNNOptions& options);
  BackboneOutput forward(const BackboneInput& input) override;
  int64_t feature_dim() const override { return layers_.out_channels(); }
  int64_t num_classes() const override { return options.unet().num_classes(); }
  std::string type_name() const override { return "spvcnn34"; }

  SPVCNNOptions options;
  torch::nn::ModuleList point_transforms{nullptr};  // Linear + BN1d + ReLU, x3
  torch::nn::Linear head{nullptr};

 private:
  UNetLayers layers_;
  std::vector<torch::nn::Sequential> transforms_;
};
TORCH_MODULE(SPVCNN);

}  // namespace limoe::backbones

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
  // "voxels": the point branch lives on the unique voxels (LiMoE's code); "points": on the raw points,
  // and the output is per point only (point_feats, logits; voxel_feats / voxel_logits undefined,
  // voxel_coords and point_to_voxel still set).
  TORCH_ARG(std::string, point_branch) = "voxels";
  // BatchNorm1d of the three point MLPs: PyTorch's defaults (momentum 0.1, eps 1e-5), as LiMoE's and
  // mmdet3d's SPVCNN build them with a bare nn.BatchNorm1d; the UNet's "bn_momentum" (0.05 / 0.02)
  // applies to its sparse BNs only.
  TORCH_ARG(double, point_bn_momentum) = 0.1;
  TORCH_ARG(double, point_bn_eps) = 1e-5;
 public:

  // The MinkUNet keys plus "dropout", "point_branch", "point_bn_momentum", "point_bn_eps"; strict
  // like MinkUNetOptions.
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

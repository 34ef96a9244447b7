// FRNet (docs/architecture.md section 6, docs/upstream.md section 2): the range-view expert: frustum feature
// encoder, 2D ResNet-34 stages with frustum<->point fusion, head fusion, FRHead and frustum heads.
// Not for: the range projection itself (ops/range_project.h) or its losses (stages/).
#pragma once

#include <torch/arg.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>
#include <nlohmann/json_fwd.hpp>

#include <string>
#include <vector>

#include "backbones/backbone.h"
#include "backbones/dense_modules.h"

namespace limoe::backbones {

// Range image of docs/architecture.md section 4 (eq. 1). Defaults: nuScenes; SemanticKITTI is 64x512, +3/-25.
struct RangeViewOptions {
  int64_t height = 32;
  int64_t width = 480;
  double fov_up = 10.0;     // degrees
  double fov_down = -30.0;  // degrees
  // "limoe": ops::range_project (double precision); "upstream": ops::frnet_project, FRNet's own
  // float32 projection, for weights imported from FRNet (docs/interop.md).
  std::string projection = "limoe";
  // > 0: FRNet's RangeInterpolation before the net (ops::range_interpolate on a height x
  // interpolate_width image, e.g. 2048 for SemanticKITTI); outputs keep the input points only.
  int64_t interpolate_width = 0;
  static RangeViewOptions from_json(const nlohmann::json& j, const std::string& json_path);
};

struct FRNetOptions {
  TORCH_ARG(int64_t, in_channels) = 4;  // point columns used (x, y, z, intensity)
  TORCH_ARG(std::vector<int64_t>, encoder_channels) = std::vector<int64_t>{64, 128, 256, 256};
  TORCH_ARG(int64_t, frustum_channels) = 16;
  TORCH_ARG(std::vector<int64_t>, stem_channels) = std::vector<int64_t>{64, 128, 128};
  TORCH_ARG(int64_t, channels) = 128;  // every 2D stage
  TORCH_ARG(std::vector<int64_t>, stage_blocks) = std::vector<int64_t>{3, 4, 6, 3};
  TORCH_ARG(std::vector<int64_t>, stage_strides) = std::vector<int64_t>{1, 2, 2, 2};
  TORCH_ARG(std::vector<int64_t>, fuse_channels) = std::vector<int64_t>{256, 128};
  TORCH_ARG(int64_t, num_classes) = 17;  // incl. the ignore class, as upstream; 0: no heads
  TORCH_ARG(double, width) = 1.0;
  TORCH_ARG(double, bn_momentum) = 0.01;
  TORCH_ARG(double, bn_eps) = 1e-3;
  TORCH_ARG(RangeViewOptions, range) = RangeViewOptions{};
 public:

  static FRNetOptions from_json(const nlohmann::json& j, const std::string& json_path);
  void validate() const;
};

class FRNetImpl : public Backbone {
 public:
  explicit FRNetImpl(const FRNetOptions& options);
  // point_feats [P, fuse_channels.back()] (the backbone's fused point features); logits from
  // FRHead; range_feats = [fused, stage 1..S] at full resolution; range_logits = frustum heads
  // on [fused, stage 2..S].
  BackboneOutput forward(const BackboneInput& input) override;
  int64_t feature_dim() const override { return point_dim_; }
  int64_t num_classes() const override { return options.num_classes(); }
  std::string type_name() const override { return "frnet"; }

  FRNetOptions options;
  // Frustum feature encoder.
  torch::nn::BatchNorm1d pre_norm{nullptr};
  torch::nn::ModuleList encoder_mlp{nullptr};
  PointLayer compression{nullptr};
  // 2D trunk and fusion.
  torch::nn::ModuleList stem{nullptr};
  PointLayer point_stem{nullptr};
  ConvBn2d fusion_stem{nullptr};
  torch::nn::ModuleList stages{nullptr};
  torch::nn::ModuleList point_fusion{nullptr};
  torch::nn::ModuleList pixel_fusion{nullptr};
  torch::nn::ModuleList attention{nullptr};
  torch::nn::ModuleList fuse_layers{nullptr};
  torch::nn::ModuleList point_fuse_layers{nullptr};
  // Heads (num_classes > 0).
  torch::nn::ModuleList decode_head{nullptr};  // FRHead: 4 point layers + classifier
  torch::nn::ModuleList frustum_heads{nullptr};

 private:
  int64_t point_dim_ = 0;
};
TORCH_MODULE(FRNet);

}  // namespace limoe::backbones

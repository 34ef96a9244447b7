// Image encoders for stage 1 (frozen teachers): the common interface, the built-in small CNN and
// a builder by config. Not for: TorchScript loading (image_encoder_torchscript.h), the 2D head.
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>
#include <nlohmann/json_fwd.hpp>

#include <memory>
#include <string>

namespace limoe::backbones {

// images [B, 3, H, W] float32, normalised (ImageNet mean/std) -> features [B, C, h, w].
class ImageEncoder : public torch::nn::Module {
 public:
  virtual at::Tensor forward(const at::Tensor& images) = 0;
  virtual int64_t feature_dim() const = 0;
};

struct SmallCnnEncoderOptions {
  TORCH_ARG(int64_t, feature_dim) = 64;
  TORCH_ARG(double, width) = 1.0;   // scales the hidden channels (32, 64)
  TORCH_ARG(int64_t, blocks) = 2;   // residual blocks at stride 4 (dilations 1, 2, 1, 2, ...)
 public:
  static SmallCnnEncoderOptions from_json(const nlohmann::json& j, const std::string& json_path);
};

// Output stride 4: conv s2 -> conv -> conv s2 -> residual blocks -> 1x1 projection.
// Output size is ceil(H / 4) x ceil(W / 4).
class SmallCnnEncoderImpl : public ImageEncoder {
 public:
  explicit SmallCnnEncoderImpl(const SmallCnnEncoderOptions& options);
  at::Tensor forward(const at::Tensor& images) override;
  int64_t feature_dim() const override { return options.feature_dim(); }

  SmallCnnEncoderOptions options;
  torch::nn::ModuleList stem{nullptr};
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::Conv2d project{nullptr};
};
TORCH_MODULE(SmallCnnEncoder);

// {"type": "small_cnn", ...} or {"type": "torchscript", "path": ..., ...}; errors name json_path.
std::shared_ptr<ImageEncoder> build_image_encoder(const nlohmann::json& cfg,
                                                  const std::string& json_path = "model.image_encoder");

// Checks images are [B, 3, H, W] float32; `who` names the caller in the error.
void check_images(const at::Tensor& images, const std::string& who);

}  // namespace limoe::backbones

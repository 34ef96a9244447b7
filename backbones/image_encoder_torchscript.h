// A user-supplied TorchScript image encoder (e.g. DINOv2 ViT-S/14, MoCo ResNet-50 exported from
// Python, see docs/image_encoders.md), frozen. Not for: training it (its weights never change).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "backbones/image_encoder.h"

namespace limoe::backbones {

struct TorchScriptImageEncoderOptions {
  explicit TorchScriptImageEncoderOptions(std::string path) : path_(std::move(path)) {}
  TORCH_ARG(std::string, path);
  // Expected output channels; 0: found by one probe forward at construction.
  TORCH_ARG(int64_t, feature_dim) = 0;
  TORCH_ARG(std::vector<int64_t>, probe_size) = std::vector<int64_t>{224, 224};
 public:
  static TorchScriptImageEncoderOptions from_json(const nlohmann::json& j, const std::string& json_path);
};

// Loads the file with torch::jit::load, puts it in eval mode, freezes its parameters, and runs
// it without autograd. Its forward must map [B, 3, H, W] to a [B, C, h, w] tensor.
class TorchScriptImageEncoderImpl : public ImageEncoder {
 public:
  explicit TorchScriptImageEncoderImpl(const TorchScriptImageEncoderOptions& options);
  ~TorchScriptImageEncoderImpl() override;
  at::Tensor forward(const at::Tensor& images) override;
  int64_t feature_dim() const override { return feature_dim_; }

  TorchScriptImageEncoderOptions options;

 private:
  struct Script;
  std::shared_ptr<Script> script_;
  int64_t feature_dim_ = 0;
};
TORCH_MODULE(TorchScriptImageEncoder);

}  // namespace limoe::backbones

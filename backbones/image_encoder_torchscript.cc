// TorchScript image encoder: torch::jit::load, frozen, no autograd.
#include "backbones/image_encoder_torchscript.h"

#include <torch/script.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <filesystem>

#include "limoe/config/config.h"

namespace limoe::backbones {

struct TorchScriptImageEncoderImpl::Script {
  torch::jit::Module module;
};

TorchScriptImageEncoderOptions TorchScriptImageEncoderOptions::from_json(const nlohmann::json& j,
                                                                         const std::string& json_path) {
  config::ConfigObject c(j, json_path, "image encoder config");
  TorchScriptImageEncoderOptions o(c.require<std::string>("path"));
  o.feature_dim(c.get<int64_t>("feature_dim", o.feature_dim()));
  o.probe_size(c.get<std::vector<int64_t>>("probe_size", o.probe_size()));
  c.get<std::string>("type", "");
  if (o.feature_dim() < 0) c.fail("feature_dim", "must be >= 0");
  if (o.probe_size().size() != 2 || o.probe_size()[0] < 1 || o.probe_size()[1] < 1)
    c.fail("probe_size", "expected [height, width] >= 1");
  c.finish();
  return o;
}

TorchScriptImageEncoderImpl::TorchScriptImageEncoderImpl(const TorchScriptImageEncoderOptions& o)
    : options(o), script_(std::make_shared<Script>()) {
  const std::string& path = o.path();
  if (!std::filesystem::is_regular_file(path))
    throw std::runtime_error("TorchScriptImageEncoder: " + path + ": no such file");
  try {
    script_->module = torch::jit::load(path);
  } catch (const std::exception& e) {
    throw std::runtime_error("TorchScriptImageEncoder: " + path + ": not a loadable TorchScript file: " + e.what());
  }
  script_->module.eval();
  for (auto p : script_->module.parameters()) p.set_requires_grad(false);
  feature_dim_ = o.feature_dim();
  if (feature_dim_ == 0) {
    at::Tensor probe = torch::zeros({1, 3, o.probe_size()[0], o.probe_size()[1]});
    feature_dim_ = forward(probe).size(1);
  }
}

TorchScriptImageEncoderImpl::~TorchScriptImageEncoderImpl() = default;

at::Tensor TorchScriptImageEncoderImpl::forward(const at::Tensor& images) {
  check_images(images, "TorchScriptImageEncoder(" + options.path() + ")");
  torch::NoGradGuard no_grad;
  c10::IValue out;
  try {
    out = script_->module.forward({images});
  } catch (const std::exception& e) {
    throw std::runtime_error("TorchScriptImageEncoder: " + options.path() + ": forward failed: " + e.what());
  }
  if (!out.isTensor())
    throw std::runtime_error("TorchScriptImageEncoder: " + options.path() +
                             ": forward must return one Tensor, got " + out.tagKind());
  at::Tensor feats = out.toTensor();
  if (feats.dim() != 4 || feats.size(0) != images.size(0))
    throw std::runtime_error("TorchScriptImageEncoder: " + options.path() +
                             ": forward must return [B, C, h, w] with B = " +
                             std::to_string(images.size(0)) + ", got rank " + std::to_string(feats.dim()));
  if (feature_dim_ > 0 && feats.size(1) != feature_dim_)
    throw std::runtime_error("TorchScriptImageEncoder: " + options.path() + ": returned " +
                             std::to_string(feats.size(1)) + " channels, expected feature_dim " +
                             std::to_string(feature_dim_));
  return feats.to(at::kFloat).contiguous();
}

}  // namespace limoe::backbones

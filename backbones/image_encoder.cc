// The small CNN image encoder and the image-encoder builder.
#include "backbones/image_encoder.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include "backbones/dense_modules.h"
#include "backbones/image_encoder_torchscript.h"
#include "limoe/config/config.h"

namespace limoe::backbones {

void check_images(const at::Tensor& images, const std::string& who) {
  TORCH_CHECK(images.defined() && images.dim() == 4 && images.size(1) == 3 &&
                  images.scalar_type() == at::kFloat,
              who, ": images must be [B, 3, H, W] float32, got ",
              images.defined() ? images.sizes() : at::IntArrayRef{});
  TORCH_CHECK(images.size(0) > 0 && images.size(2) > 0 && images.size(3) > 0, who,
              ": empty image batch ", images.sizes());
}

SmallCnnEncoderOptions SmallCnnEncoderOptions::from_json(const nlohmann::json& j,
                                                         const std::string& json_path) {
  config::ConfigObject c(j, json_path, "image encoder config");
  SmallCnnEncoderOptions o;
  o.feature_dim(c.get<int64_t>("feature_dim", o.feature_dim()));
  o.width(c.get<double>("width", o.width()));
  o.blocks(c.get<int64_t>("blocks", o.blocks()));
  c.get<std::string>("type", "");
  if (o.feature_dim() < 1) c.fail("feature_dim", "must be >= 1");
  if (!(o.width() > 0)) c.fail("width", "must be > 0");
  if (o.blocks() < 0) c.fail("blocks", "must be >= 0");
  c.finish();
  return o;
}

SmallCnnEncoderImpl::SmallCnnEncoderImpl(const SmallCnnEncoderOptions& o) : options(o) {
  const int64_t c1 = scale_width(32, o.width()), c2 = scale_width(64, o.width());
  const double eps = 1e-5, m = 0.1;
  stem = register_module("stem", torch::nn::ModuleList());
  stem->push_back(ConvBn2d(3, c1, 3, 2, Act::kReLU, eps, m));
  stem->push_back(ConvBn2d(c1, c1, 3, 1, Act::kReLU, eps, m));
  stem->push_back(ConvBn2d(c1, c2, 3, 2, Act::kReLU, eps, m));
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t b = 0; b < o.blocks(); ++b) {
    // Alternate dilations 1 and 2: more context at stride 4 without losing resolution.
    torch::nn::ModuleList block;
    block->push_back(ConvBn2d(c2, c2, 3, 1, Act::kReLU, eps, m, b % 2 ? 2 : 1));
    block->push_back(ConvBn2d(c2, c2, 3, 1, Act::kNone, eps, m, b % 2 ? 2 : 1));
    blocks->push_back(block);
  }
  project = register_module("project", torch::nn::Conv2d(torch::nn::Conv2dOptions(c2, o.feature_dim(), 1)));
}

at::Tensor SmallCnnEncoderImpl::forward(const at::Tensor& images) {
  check_images(images, "SmallCnnEncoder");
  at::Tensor x = images;
  for (size_t i = 0; i < stem->size(); ++i) x = stem->ptr<ConvBn2dImpl>(i)->forward(x);
  for (size_t b = 0; b < blocks->size(); ++b) {
    auto block = blocks->ptr<torch::nn::ModuleListImpl>(b);
    at::Tensor h = block->ptr<ConvBn2dImpl>(1)->forward(block->ptr<ConvBn2dImpl>(0)->forward(x));
    x = torch::relu(h + x);
  }
  return project(x);
}

std::shared_ptr<ImageEncoder> build_image_encoder(const nlohmann::json& cfg,
                                                  const std::string& json_path) {
  if (!cfg.is_object() || !cfg.contains("type") || !cfg.at("type").is_string())
    throw std::runtime_error("image encoder config: " + json_path +
                             ".type: missing (one of small_cnn, torchscript)");
  const std::string type = cfg.at("type").get<std::string>();
  if (type == "small_cnn") return SmallCnnEncoder(SmallCnnEncoderOptions::from_json(cfg, json_path)).ptr();
  if (type == "torchscript")
    return TorchScriptImageEncoder(TorchScriptImageEncoderOptions::from_json(cfg, json_path)).ptr();
  throw std::runtime_error("image encoder config: " + json_path + ".type: unknown image encoder \"" +
                           type + "\" (known: small_cnn, torchscript)");
}

}  // namespace limoe::backbones

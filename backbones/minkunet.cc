// MinkUNet-34: stem, 4 encoder levels (k2 s2 conv + BasicBlocks), 4 decoder levels (transposed
// k2 s2 conv reusing the encoder's maps, concat, BasicBlocks).
#include "backbones/minkunet.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"

namespace limoe::backbones {

namespace {
const char* kMinkunetConfigSource = "backbone config";
}

MinkUNetOptions MinkUNetOptions::read(config::ConfigObject& c) {
  MinkUNetOptions o;
  o.in_channels(c.get<int64_t>("in_channels", o.in_channels()));
  o.stem_channels(c.get<int64_t>("stem_channels", o.stem_channels()));
  o.encoder_channels(c.get<std::vector<int64_t>>("encoder_channels", o.encoder_channels()));
  o.decoder_channels(c.get<std::vector<int64_t>>("decoder_channels", o.decoder_channels()));
  o.encoder_blocks(c.get<std::vector<int64_t>>("encoder_blocks", o.encoder_blocks()));
  o.decoder_blocks(c.get<std::vector<int64_t>>("decoder_blocks", o.decoder_blocks()));
  o.width(c.get<double>("width", o.width()));
  o.bn_momentum(c.get<double>("bn_momentum", o.bn_momentum()));
  o.bn_eps(c.get<double>("bn_eps", o.bn_eps()));
  o.num_classes(c.get<int64_t>("num_classes", o.num_classes()));
  if (c.has("voxel")) o.voxel(VoxelViewOptions::from_json(c.raw("voxel"), c.key_path("voxel")));
  o.voxel().json_path = c.key_path("voxel");  // errors about the data name the config keys
  c.get<std::string>("type", "");
  try {
    o.validate();
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string(kMinkunetConfigSource) + ": " + c.path() + ": " + e.what());
  }
  return o;
}

MinkUNetOptions MinkUNetOptions::from_json(const nlohmann::json& j, const std::string& json_path) {
  config::ConfigObject c(j, json_path, kMinkunetConfigSource);
  MinkUNetOptions o = read(c);
  c.finish();
  return o;
}

void MinkUNetOptions::validate() const {
  auto positive = [](const std::vector<int64_t>& v, const char* name, size_t n) {
    TORCH_CHECK(v.size() == n, name, ": expected ", n, " values, got ", v.size());
    for (int64_t x : v) TORCH_CHECK(x >= 1, name, ": every value must be >= 1");
  };
  const size_t levels = encoder_channels().size();
  TORCH_CHECK(levels >= 1, "encoder_channels: at least one level");
  positive(encoder_channels(), "encoder_channels", levels);
  positive(decoder_channels(), "decoder_channels", levels);
  positive(encoder_blocks(), "encoder_blocks", levels);
  positive(decoder_blocks(), "decoder_blocks", levels);
  TORCH_CHECK(in_channels() >= 1 && stem_channels() >= 1, "in_channels, stem_channels: must be >= 1");
  TORCH_CHECK(width() > 0, "width: must be > 0");
  TORCH_CHECK(num_classes() >= 0, "num_classes: must be >= 0");
  TORCH_CHECK(bn_momentum() >= 0 && bn_momentum() <= 1 && bn_eps() > 0,
              "bn_momentum in [0, 1] and bn_eps > 0 required");
  voxel().validate("voxel");
}

UNetDecoderLevelImpl::UNetDecoderLevelImpl(int64_t in, int64_t skip, int64_t out, int64_t nblocks,
                                           const NormOptions& n) {
  up = register_module("up", SparseConvBlock(SparseConv3dOptions(in, out, 2).stride(2).transposed(true), n));
  blocks = register_module("blocks", SparseSequential());
  for (int64_t b = 0; b < nblocks; ++b) blocks->push_back(SparseBasicBlock(b == 0 ? out + skip : out, out, n));
}

void UNetLayers::build(torch::nn::Module& owner, const MinkUNetOptions& o) {
  const double w = o.width();
  NormOptions n{o.bn_eps(), o.bn_momentum()};
  stem_ch = scale_width(o.stem_channels(), w);
  for (int64_t c : o.encoder_channels()) enc_ch.push_back(scale_width(c, w));
  for (int64_t c : o.decoder_channels()) dec_ch.push_back(scale_width(c, w));
  const size_t levels = enc_ch.size();

  stem = owner.register_module("stem", SparseSequential());
  stem->push_back(SparseConvBlock(SparseConv3dOptions(o.in_channels(), stem_ch, 3), n));
  stem->push_back(SparseConvBlock(SparseConv3dOptions(stem_ch, stem_ch, 3), n));

  encoder = owner.register_module("encoder", torch::nn::ModuleList());
  int64_t ch = stem_ch;
  std::vector<int64_t> skips{stem_ch};
  for (size_t l = 0; l < levels; ++l) {
    SparseSequential level;
    level->push_back(SparseConvBlock(SparseConv3dOptions(ch, ch, 2).stride(2), n));
    for (int64_t b = 0; b < o.encoder_blocks()[l]; ++b) {
      level->push_back(SparseBasicBlock(b == 0 ? ch : enc_ch[l], enc_ch[l], n));
    }
    ch = enc_ch[l];
    skips.push_back(ch);
    encoder->push_back(level);
    encoder_levels.push_back(level);
  }
  decoder = owner.register_module("decoder", torch::nn::ModuleList());
  for (size_t l = 0; l < levels; ++l) {
    const int64_t skip = skips[levels - 1 - l];  // enc3, enc2, enc1, stem for 4 levels
    UNetDecoderLevel level(ch, skip, dec_ch[l], o.decoder_blocks()[l], n);
    ch = dec_ch[l];
    decoder->push_back(level);
    decoder_levels.push_back(level);
  }
}

MinkUNetImpl::MinkUNetImpl(const MinkUNetOptions& o) : options(o) {
  options.validate();
  layers_.build(*this, options);
  if (options.num_classes() > 0)
    head = register_module("head", torch::nn::Linear(layers_.out_channels(), options.num_classes()));
}

SparseTensor MinkUNetImpl::forward_sparse(const SparseTensor& input) {
  SparseTensor x = layers_.stem(input);
  std::vector<SparseTensor> laterals{x};
  for (auto& level : layers_.encoder_levels) {
    x = level(x);
    laterals.push_back(x);
  }
  const size_t levels = layers_.encoder_levels.size();
  for (size_t l = 0; l < levels; ++l) {
    auto& level = layers_.decoder_levels[l];
    x = level->up(x);
    x = level->blocks(sparse_cat(x, laterals[levels - 1 - l]));
  }
  return x;
}

BackboneOutput MinkUNetImpl::forward(const BackboneInput& input) {
  const int64_t batch_size = input.validate();
  VoxelView view = compute_voxel_view(input.points, input.batch_index, batch_size,
                                      options.in_channels(), options.voxel());
  SparseTensor x = SparseTensor::create(view.feats, view.coords, input.stats);
  SparseTensor y = forward_sparse(x);
  y.feats = y.feats.to(at::kFloat);  // the output contract is float32 whatever the layers computed in
  BackboneOutput out;
  out.voxel_feats = y.feats;
  out.voxel_coords = view.coords;
  out.point_to_voxel = view.inverse;
  out.point_feats = y.feats.index_select(0, view.inverse);
  if (head) {
    out.voxel_logits = head(y.feats);
    if (input.stats) input.stats->multiply_adds += y.size() * y.channels() * options.num_classes();
    out.logits = out.voxel_logits.index_select(0, view.inverse);
  }
  return out;
}

}  // namespace limoe::backbones

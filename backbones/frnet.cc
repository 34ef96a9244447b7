// FRNet forward: range projection, frustum encoder, 2D stages with point/frustum fusion, heads.
#include "backbones/frnet.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <stdexcept>
#include <string>

#include "limoe/config/config.h"
#include "ops/frnet_range.h"
#include "ops/range_project.h"
#include "ops/scatter_reduce.h"

namespace limoe::backbones {

namespace {
const char* kFrnetConfigSource = "backbone config";

std::vector<int64_t> scaled(const std::vector<int64_t>& v, double w) {
  std::vector<int64_t> r;
  for (int64_t c : v) r.push_back(scale_width(c, w));
  return r;
}

// Per-point index into the flattened [B * h * w] pixels of a map at cumulative stride s.
struct PixelIndex {
  int64_t h = 0, w = 0;
  at::Tensor index;  // [P] int64
};

PixelIndex pixel_index(const at::Tensor& batch, const at::Tensor& rows, const at::Tensor& cols,
                       int64_t stride, int64_t h, int64_t w) {
  PixelIndex p{h, w, {}};
  at::Tensor r = stride == 1 ? rows : rows.div(stride, "floor");
  at::Tensor c = stride == 1 ? cols : cols.div(stride, "floor");
  p.index = (batch * h + r) * w + c;
  return p;
}

// Range2Point: the pixel of each point (nearest; no interpolation, as upstream).
// Gathers along the pixel axis of a [C, B*H*W] view and returns its transpose (a strided [P, C]
// that cat and linear read as is): the same values as copying the map to [B*H*W, C] rows and
// selecting rows, ~5x faster (90 vs 490 ms for 124,668 points at C = 256 on 64x512) because no
// full-map copy is made and each channel's gather stays in cache.
at::Tensor pixel_to_point(const at::Tensor& map, const PixelIndex& p) {
  const int64_t b = map.size(0), c = map.size(1);
  at::Tensor planes = b == 1 ? map.reshape({c, p.h * p.w})
                             : map.transpose(0, 1).reshape({c, b * p.h * p.w});
  return planes.index_select(1, p.index).t();
}

// Point2Frustum: scatter-max of the point features per pixel, as an image (empty pixels 0).
at::Tensor point_to_pixel(const at::Tensor& feats, const PixelIndex& p, int64_t batch_size) {
  at::Tensor flat = ops::scatter_reduce(feats, p.index, batch_size * p.h * p.w, "max");
  return flat.view({batch_size, p.h, p.w, feats.size(1)}).permute({0, 3, 1, 2}).contiguous();
}

}  // namespace

constexpr int64_t kMaxRangeHeight = 1024;
constexpr int64_t kMaxRangeWidth = 16384;

RangeViewOptions RangeViewOptions::from_json(const nlohmann::json& j, const std::string& json_path) {
  config::ConfigObject c(j, json_path, kFrnetConfigSource);
  RangeViewOptions o;
  o.height = c.get<int64_t>("height", o.height);
  o.width = c.get<int64_t>("width", o.width);
  o.fov_up = c.get<double>("fov_up", o.fov_up);
  o.fov_down = c.get<double>("fov_down", o.fov_down);
  o.projection = c.get<std::string>("projection", o.projection);
  o.interpolate_width = c.get<int64_t>("interpolate_width", o.interpolate_width);
  if (o.projection != "limoe" && o.projection != "upstream")
    c.fail("projection", "expected \"limoe\" or \"upstream\", got \"" + o.projection + "\"");
  if (o.interpolate_width < 0 || o.interpolate_width > (1 << 20)) c.fail("interpolate_width", "must be in [0, 2^20]");
  // Upper bounds far above any LiDAR's (64 beams x 2048 azimuth steps on SemanticKITTI): a
  // range image of 1e6 columns would allocate tens of GB per layer before failing somewhere deep.
  if (o.height < 1 || o.height > kMaxRangeHeight)
    c.fail("height", "expected 1 to " + std::to_string(kMaxRangeHeight) + " rows, got " + std::to_string(o.height));
  if (o.width < 1 || o.width > kMaxRangeWidth)
    c.fail("width", "expected 1 to " + std::to_string(kMaxRangeWidth) + " columns, got " + std::to_string(o.width));
  if (!(o.fov_up > o.fov_down)) c.fail("fov_up", "must be greater than fov_down");
  c.finish();
  return o;
}

FRNetOptions FRNetOptions::from_json(const nlohmann::json& j, const std::string& json_path) {
  config::ConfigObject c(j, json_path, kFrnetConfigSource);
  FRNetOptions o;
  o.in_channels(c.get<int64_t>("in_channels", o.in_channels()));
  o.encoder_channels(c.get<std::vector<int64_t>>("encoder_channels", o.encoder_channels()));
  o.frustum_channels(c.get<int64_t>("frustum_channels", o.frustum_channels()));
  o.stem_channels(c.get<std::vector<int64_t>>("stem_channels", o.stem_channels()));
  o.channels(c.get<int64_t>("channels", o.channels()));
  o.stage_blocks(c.get<std::vector<int64_t>>("stage_blocks", o.stage_blocks()));
  o.stage_strides(c.get<std::vector<int64_t>>("stage_strides", o.stage_strides()));
  o.fuse_channels(c.get<std::vector<int64_t>>("fuse_channels", o.fuse_channels()));
  o.num_classes(c.get<int64_t>("num_classes", o.num_classes()));
  o.width(c.get<double>("width", o.width()));
  o.bn_momentum(c.get<double>("bn_momentum", o.bn_momentum()));
  o.bn_eps(c.get<double>("bn_eps", o.bn_eps()));
  if (c.has("range")) o.range(RangeViewOptions::from_json(c.raw("range"), c.key_path("range")));
  c.get<std::string>("type", "");
  c.finish();
  try {
    o.validate();
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string(kFrnetConfigSource) + ": " + json_path + ": " + e.what());
  }
  return o;
}

void FRNetOptions::validate() const {
  auto positive = [](const std::vector<int64_t>& v, const char* name) {
    TORCH_CHECK(!v.empty(), name, ": must not be empty");
    for (int64_t x : v) TORCH_CHECK(x >= 1, name, ": every value must be >= 1");
  };
  positive(encoder_channels(), "encoder_channels");
  positive(stem_channels(), "stem_channels");
  positive(stage_blocks(), "stage_blocks");
  positive(stage_strides(), "stage_strides");
  TORCH_CHECK(stage_blocks().size() == stage_strides().size(),
              "stage_blocks and stage_strides: lengths differ");
  TORCH_CHECK(fuse_channels().size() == 2 && fuse_channels()[0] >= 1 && fuse_channels()[1] >= 1,
              "fuse_channels: expected 2 positive values");
  TORCH_CHECK(in_channels() >= 3, "in_channels: must be >= 3 (x, y, z first)");
  TORCH_CHECK(frustum_channels() >= 1 && channels() >= 1, "frustum_channels, channels: must be >= 1");
  TORCH_CHECK(num_classes() >= 0, "num_classes: must be >= 0");
  TORCH_CHECK(width() > 0, "width: must be > 0");
  TORCH_CHECK(bn_momentum() >= 0 && bn_momentum() <= 1 && bn_eps() > 0,
              "bn_momentum in [0, 1] and bn_eps > 0 required");
}

FRNetImpl::FRNetImpl(const FRNetOptions& o) : options(o) {
  options.validate();
  const double w = o.width(), eps = o.bn_eps(), m = o.bn_momentum();
  const auto enc = scaled(o.encoder_channels(), w);
  const auto stem_ch = scaled(o.stem_channels(), w);
  const auto fuse = scaled(o.fuse_channels(), w);
  const int64_t frustum = scale_width(o.frustum_channels(), w);
  const int64_t ch = scale_width(o.channels(), w);
  const size_t num_stages = o.stage_blocks().size();
  point_dim_ = fuse[1];

  // Frustum feature encoder: 8 inputs = point columns + range + offset to the frustum mean.
  const int64_t point_in = o.in_channels() + 1 + 3;
  pre_norm = register_module("pre_norm", torch::nn::BatchNorm1d(torch::nn::BatchNorm1dOptions(point_in).eps(eps).momentum(m)));
  encoder_mlp = register_module("encoder_mlp", torch::nn::ModuleList());
  int64_t in = point_in;
  for (size_t i = 0; i < enc.size(); ++i) {
    const bool last = i + 1 == enc.size();
    encoder_mlp->push_back(PointLayer(in, enc[i], /*bias=*/last, /*norm=*/!last, /*relu=*/!last, eps, m));
    in = enc[i];
  }
  compression = register_module("compression", PointLayer(enc.back(), frustum, true, false, true, eps, m));

  stem = register_module("stem", torch::nn::ModuleList());
  in = frustum;
  for (int64_t c : stem_ch) {
    stem->push_back(ConvBn2d(in, c, 3, 1, Act::kHSwish, eps, m));
    in = c;
  }
  point_stem = register_module("point_stem", PointLayer(stem_ch.back() + enc.back(), ch, false, true, true, eps, m));
  fusion_stem = register_module("fusion_stem", ConvBn2d(ch + stem_ch.back(), ch, 3, 1, Act::kHSwish, eps, m));

  stages = register_module("stages", torch::nn::ModuleList());
  point_fusion = register_module("point_fusion", torch::nn::ModuleList());
  pixel_fusion = register_module("pixel_fusion", torch::nn::ModuleList());
  attention = register_module("attention", torch::nn::ModuleList());
  for (size_t s = 0; s < num_stages; ++s) {
    torch::nn::ModuleList stage;
    for (int64_t b = 0; b < o.stage_blocks()[s]; ++b)
      stage->push_back(BasicBlock2d(ch, ch, b == 0 ? o.stage_strides()[s] : 1, eps, m));
    stages->push_back(stage);
    point_fusion->push_back(PointLayer(2 * ch, ch, false, true, true, eps, m));
    pixel_fusion->push_back(ConvBn2d(2 * ch, ch, 3, 1, Act::kHSwish, eps, m));
    torch::nn::ModuleList att;
    att->push_back(ConvBn2d(ch, ch, 3, 1, Act::kHSwish, eps, m));
    att->push_back(ConvBn2d(ch, ch, 3, 1, Act::kSigmoid, eps, m));
    attention->push_back(att);
  }
  const int64_t all = ch * static_cast<int64_t>(num_stages + 1);
  fuse_layers = register_module("fuse_layers", torch::nn::ModuleList());
  fuse_layers->push_back(ConvBn2d(all, fuse[0], 3, 1, Act::kHSwish, eps, m));
  fuse_layers->push_back(ConvBn2d(fuse[0], fuse[1], 3, 1, Act::kHSwish, eps, m));
  point_fuse_layers = register_module("point_fuse_layers", torch::nn::ModuleList());
  point_fuse_layers->push_back(PointLayer(all, fuse[0], false, true, true, eps, m));
  point_fuse_layers->push_back(PointLayer(fuse[0], fuse[1], false, true, true, eps, m));

  if (o.num_classes() > 0) {
    // FRHead: widths chosen so each layer can add its residual: backbone point features, then
    // the encoder's stages from the second-to-last down to the first.
    decode_head = register_module("decode_head", torch::nn::ModuleList());
    in = fuse[1];
    std::vector<int64_t> widths{fuse[1]};
    for (int64_t i = static_cast<int64_t>(enc.size()) - 2; i >= 0; --i) widths.push_back(enc[i]);
    for (int64_t wd : widths) {
      decode_head->push_back(PointLayer(in, wd, false, true, true, eps, m));
      in = wd;
    }
    decode_head->push_back(torch::nn::Linear(in, o.num_classes()));
    frustum_heads = register_module("frustum_heads", torch::nn::ModuleList());
    const int64_t heads = 1 + static_cast<int64_t>(num_stages) - 1;  // fused + stages 2..S
    for (int64_t i = 0; i < heads; ++i)
      frustum_heads->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(i == 0 ? fuse[1] : ch, o.num_classes(), 1)));
  }
}

BackboneOutput FRNetImpl::forward(const BackboneInput& input) {
  const int64_t batch = input.validate();
  ForwardStats* st = input.stats;
  const RangeViewOptions& rv = options.range();
  const int64_t H = rv.height, W = rv.width;
  if (input.points.size(1) < options.in_channels())
    throw std::runtime_error("FRNet backbone in_channels: " + std::to_string(options.in_channels()) +
                             ", but the scans have " + std::to_string(input.points.size(1)) +
                             " columns (x, y, z, then features); expected 3 to " + std::to_string(input.points.size(1)));
  // FRNet's RangeInterpolation adds points in the holes of a finer image; they take part in the
  // forward and are cut off the outputs at the end.
  const int64_t num_input = input.points.size(0);
  at::Tensor cloud = input.points, b = input.batch_index;
  if (rv.interpolate_width > 0)
    std::tie(cloud, b) = ops::range_interpolate(input.points.slice(1, 0, options.in_channels()).contiguous(),
                                                 input.batch_index, H, rv.interpolate_width, rv.fov_up, rv.fov_down);
  at::Tensor xyz = cloud.slice(1, 0, 3).contiguous();
  at::Tensor rows, cols, depth;
  if (rv.projection == "upstream") {
    std::tie(rows, cols) = ops::frnet_project(xyz, H, W, rv.fov_up, rv.fov_down);
    depth = at::norm(xyz, 2, {1});
  } else {
    std::tie(rows, cols, depth) = ops::range_project(xyz, H, W, rv.fov_up, rv.fov_down);
  }

  // Frustum feature encoder.
  PixelIndex full = pixel_index(b, rows, cols, 1, H, W);
  auto uniq = at::_unique2(full.index, /*sorted=*/true, /*return_inverse=*/true, false);
  at::Tensor frustum_ids = std::get<0>(uniq);
  at::Tensor inverse = std::get<1>(uniq);
  const int64_t num_frustums = frustum_ids.size(0);
  at::Tensor centre = ops::scatter_reduce(xyz, inverse, num_frustums, "mean");
  at::Tensor f = at::cat({cloud.slice(1, 0, options.in_channels()), depth.unsqueeze(1),
                          xyz - centre.index_select(0, inverse)},
                         1);
  f = pre_norm(f);
  std::vector<at::Tensor> enc_feats;
  for (size_t i = 0; i < encoder_mlp->size(); ++i) {
    f = encoder_mlp->ptr<PointLayerImpl>(i)->forward(f, st);
    enc_feats.push_back(f);
  }
  at::Tensor frustum = compression->forward(ops::scatter_reduce(f, inverse, num_frustums, "max"), st);
  at::Tensor image = at::zeros({batch * H * W, frustum.size(1)}, frustum.options())
                         .index_copy(0, frustum_ids, frustum)
                         .view({batch, H, W, frustum.size(1)})
                         .permute({0, 3, 1, 2})
                         .contiguous();

  // Stem and its fusion.
  at::Tensor x = image;
  for (size_t i = 0; i < stem->size(); ++i) x = stem->ptr<ConvBn2dImpl>(i)->forward(x, st);
  at::Tensor point = point_stem->forward_parts({pixel_to_point(x, full), enc_feats.back()}, st);
  x = fusion_stem->forward(at::cat({point_to_pixel(point, full, batch), x}, 1), st);
  std::vector<at::Tensor> maps{x};
  std::vector<at::Tensor> points{point};

  int64_t stride = 1;
  for (size_t s = 0; s < stages->size(); ++s) {
    auto stage = stages->ptr<torch::nn::ModuleListImpl>(s);
    for (size_t k = 0; k < stage->size(); ++k) x = stage->ptr<BasicBlock2dImpl>(k)->forward(x, st);
    stride *= options.stage_strides()[s];
    PixelIndex pix = pixel_index(b, rows, cols, stride, x.size(2), x.size(3));
    point = point_fusion->ptr<PointLayerImpl>(s)->forward_parts({pixel_to_point(x, pix), point}, st);
    at::Tensor fused = pixel_fusion->ptr<ConvBn2dImpl>(s)->forward(
        at::cat({point_to_pixel(point, pix, batch), x}, 1), st);
    auto att = attention->ptr<torch::nn::ModuleListImpl>(s);
    at::Tensor a = att->ptr<ConvBn2dImpl>(1)->forward(att->ptr<ConvBn2dImpl>(0)->forward(fused, st), st);
    // fused is pixel_fusion's fresh output and no longer needed: reuse it in inference.
    x = inference_mode(*this) ? fused.mul_(a).add_(x) : fused * a + x;
    maps.push_back(x);
    points.push_back(point);
  }
  namespace F = torch::nn::functional;
  for (auto& mp : maps) {
    if (mp.size(2) != H || mp.size(3) != W)
      mp = F::interpolate(mp, F::InterpolateFuncOptions()
                                  .size(std::vector<int64_t>{H, W})
                                  .mode(torch::kBilinear)
                                  .align_corners(true));
  }
  at::Tensor fused_map = at::cat(maps, 1);
  for (size_t i = 0; i < fuse_layers->size(); ++i)
    fused_map = fuse_layers->ptr<ConvBn2dImpl>(i)->forward(fused_map, st);
  at::Tensor point_out = point_fuse_layers->ptr<PointLayerImpl>(0)->forward_parts(points, st);
  for (size_t i = 1; i < point_fuse_layers->size(); ++i)
    point_out = point_fuse_layers->ptr<PointLayerImpl>(i)->forward(point_out, st);

  BackboneOutput out;
  out.point_feats = point_out;
  out.range_rows = rows;
  out.range_cols = cols;
  out.range_feats = maps;
  out.range_feats[0] = fused_map;
  if (decode_head) {
    // FRHead: the fused map at each point, then point layers with residual adds.
    at::Tensor h = pixel_to_point(fused_map, full);
    const size_t layers = decode_head->size() - 1;
    for (size_t i = 0; i < layers; ++i) {
      h = decode_head->ptr<PointLayerImpl>(i)->forward(h, st);
      h = h + (i == 0 ? point_out : enc_feats[enc_feats.size() - 1 - i]);
    }
    out.logits = decode_head->ptr<torch::nn::LinearImpl>(layers)->forward(h);
    if (st) st->multiply_adds += out.logits.numel() * h.size(1);
    for (size_t i = 0; i < frustum_heads->size(); ++i) {
      const at::Tensor& src = i == 0 ? out.range_feats[0] : out.range_feats[i + 1];
      out.range_logits.push_back(frustum_heads->ptr<torch::nn::Conv2dImpl>(i)->forward(src));
      if (st) st->multiply_adds += out.range_logits.back().numel() * src.size(1);
    }
  }
  if (cloud.size(0) != num_input) {  // drop the interpolated points
    out.point_feats = out.point_feats.slice(0, 0, num_input);
    out.range_rows = out.range_rows.slice(0, 0, num_input);
    out.range_cols = out.range_cols.slice(0, 0, num_input);
    if (out.logits.defined()) out.logits = out.logits.slice(0, 0, num_input);
  }
  return out;
}

}  // namespace limoe::backbones

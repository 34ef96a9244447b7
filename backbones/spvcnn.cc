// SPVCNN forward: the MinkUNet pass with point <-> voxel fusion after the stem, enc4, dec2, dec4.
#include "backbones/spvcnn.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include "backbones/dense_modules.h"
#include "limoe/config/config.h"
#include "ops/devoxelize.h"
#include "ops/scatter_reduce.h"

namespace limoe::backbones {

SPVCNNOptions SPVCNNOptions::from_json(const nlohmann::json& j, const std::string& json_path) {
  config::ConfigObject c(j, json_path, "backbone config");
  SPVCNNOptions o;
  o.unet(MinkUNetOptions::read(c));
  o.dropout(c.get<double>("dropout", o.dropout()));
  o.point_branch(c.get<std::string>("point_branch", o.point_branch()));
  o.point_bn_momentum(c.get<double>("point_bn_momentum", o.point_bn_momentum()));
  o.point_bn_eps(c.get<double>("point_bn_eps", o.point_bn_eps()));
  if (!(o.point_bn_momentum() >= 0 && o.point_bn_momentum() <= 1)) c.fail("point_bn_momentum", "must be in [0, 1]");
  if (!(o.point_bn_eps() > 0)) c.fail("point_bn_eps", "must be > 0");
  if (o.dropout() < 0 || o.dropout() >= 1) c.fail("dropout", "must be in [0, 1)");
  if (o.point_branch() != "voxels" && o.point_branch() != "points")
    c.fail("point_branch", "expected \"voxels\" or \"points\", got \"" + o.point_branch() + "\"");
  c.finish();
  return o;
}

namespace {

// The point side of SPVCNN: positions in stride-1 voxel units and each row's stride-1 voxel.
struct PointTensor {
  at::Tensor feats;      // [Q, C]
  at::Tensor positions;  // [Q, 3] float32
  at::Tensor base;       // [Q, 4] int32: (b, x, y, z) of the stride-1 voxel holding the row
  at::Tensor batch;      // [Q] int64
};

// Trilinear interpolation of x's features at the point positions (voxel units of x's level).
at::Tensor voxel_to_point(const SparseTensor& x, const PointTensor& z) {
  at::Tensor pos = x.stride == 1 ? z.positions : z.positions / static_cast<float>(x.stride);
  // devoxelize is float32 / float64: bf16 voxel features (backbones/precision.h) come back to fp32.
  return ops::devoxelize(x.feats.to(at::kFloat), x.coords, pos.contiguous(), z.batch);
}

// Row of x's level holding each point: floor(base / stride) looked up in x's coordinates.
at::Tensor point_rows(const SparseTensor& x, const PointTensor& z) {
  if (x.stride == 1 && z.base.data_ptr() == x.coords.data_ptr()) {
    return at::arange(x.size(), z.batch.options());
  }
  at::Tensor q = z.base.clone();
  if (x.stride > 1) q.slice(1, 1, 4).div_(static_cast<int>(x.stride), "floor");
  at::Tensor rows = lookup_coords(q, x.coords);
  TORCH_CHECK(rows.numel() == 0 || rows.min().item<int64_t>() >= 0,
              "SPVCNN: a point has no voxel at tensor stride ", x.stride);
  return rows;
}

// Scatter-mean of the point features into x's voxels (replaces x's features).
SparseTensor point_to_voxel(const SparseTensor& x, const PointTensor& z) {
  return x.with_feats(ops::scatter_reduce(z.feats, point_rows(x, z), x.size(), "mean"));
}

// A point MLP (Linear, BatchNorm1d, ReLU) in inference: the Linear on ops::dense_linear (AVX-512 /
// AVX512_BF16 tile kernels, float32 result for fp32 and bf16 weights alike), then the BatchNorm
// and ReLU in place on that fresh output.
at::Tensor point_mlp_inference(torch::nn::SequentialImpl& mlp, const at::Tensor& x) {
  auto* lin = mlp.ptr(0)->as<torch::nn::Linear>();
  auto* bn = mlp.ptr(1)->as<torch::nn::BatchNorm1d>();
  TORCH_CHECK(lin && bn && mlp.size() == 3, "SPVCNN: a point MLP must be Linear, BatchNorm1d, ReLU");
  at::Tensor y = linear_inference(*lin, {x});
  batch_norm_eval_(y, *bn);
  return torch::relu_(y);
}

}  // namespace

SPVCNNImpl::SPVCNNImpl(const SPVCNNOptions& o) : options(o) {
  options.unet().validate();
  layers_.build(*this, options.unet());
  const MinkUNetOptions& u = options.unet();
  const NormOptions n{options.point_bn_eps(), options.point_bn_momentum()};
  const size_t levels = layers_.enc_ch.size();
  TORCH_CHECK(levels >= 3, "SPVCNN: needs at least 3 levels (fusion after the second decoder level)");
  // Point MLPs: stem -> bottleneck, bottleneck -> decoder level 2, level 2 -> output.
  const std::vector<std::pair<int64_t, int64_t>> dims{
      {layers_.stem_ch, layers_.enc_ch.back()},
      {layers_.enc_ch.back(), layers_.dec_ch[1]},
      {layers_.dec_ch[1], layers_.dec_ch.back()}};
  point_transforms = register_module("point_transforms", torch::nn::ModuleList());
  for (auto [in, out] : dims) {
    torch::nn::Sequential mlp(
        torch::nn::Linear(in, out),
        torch::nn::BatchNorm1d(torch::nn::BatchNorm1dOptions(out).eps(n.eps).momentum(n.momentum)),
        torch::nn::ReLU());
    point_transforms->push_back(mlp);
    transforms_.push_back(mlp);
  }
  if (u.num_classes() > 0)
    head = register_module("head", torch::nn::Linear(layers_.out_channels(), u.num_classes()));
}

BackboneOutput SPVCNNImpl::forward(const BackboneInput& input) {
  const int64_t batch_size = input.validate();
  const MinkUNetOptions& u = options.unet();
  VoxelView view = compute_voxel_view(input.points, input.batch_index, batch_size, u.in_channels(),
                                      u.voxel());
  SparseTensor x = SparseTensor::create(view.feats, view.coords, input.stats);
  const bool on_points = options.point_branch() == "points";
  PointTensor z;
  if (on_points) {
    z.positions = view.positions;
    z.base = view.coords.index_select(0, view.inverse);
    z.batch = input.batch_index;
  } else {
    z.positions = view.coords.slice(1, 1, 4).to(at::kFloat).contiguous();
    z.base = view.coords;
    z.batch = view.coords.select(1, 0).to(at::kLong);
  }
  auto count_linear = [&](int64_t rows, int64_t in, int64_t out) {
    if (input.stats) input.stats->multiply_adds += rows * in * out;
  };
  auto fuse = [&](const SparseTensor& v, size_t t) {
    at::Tensor f = voxel_to_point(v, z);
    count_linear(z.feats.size(0), z.feats.size(1), f.size(1));
    if (inference_mode(*this)) return f + point_mlp_inference(*transforms_[t], z.feats);
    const at::Tensor& w = transforms_[t]->ptr<torch::nn::LinearImpl>(0)->weight;
    return f + transforms_[t]->forward(z.feats.to(w.scalar_type()));
  };
  auto dropout = [&](const SparseTensor& v) {
    return v.with_feats(torch::dropout(v.feats, options.dropout(), is_training()));
  };

  x = layers_.stem(x);
  z.feats = voxel_to_point(x, z);
  x = point_to_voxel(x, z);
  std::vector<SparseTensor> laterals{x};
  for (auto& level : layers_.encoder_levels) {
    x = level(x);
    laterals.push_back(x);
  }
  z.feats = fuse(x, 0);
  x = dropout(point_to_voxel(x, z));
  const size_t levels = layers_.encoder_levels.size();
  for (size_t l = 0; l < levels; ++l) {
    auto& level = layers_.decoder_levels[l];
    x = level->up(x);
    x = level->blocks(sparse_cat(x, laterals[levels - 1 - l]));
    if (l == 1) {
      z.feats = fuse(x, 1);
      x = dropout(point_to_voxel(x, z));
    }
  }
  at::Tensor out_feats = fuse(x, 2);
  BackboneOutput out;
  out.voxel_coords = view.coords;
  out.point_to_voxel = view.inverse;
  if (on_points) {
    // Per point only: the voxels' own features are the decoder's before the last fusion, so
    // voxel_feats stays undefined and every consumer (stage-1 and CML embeddings, which use
    // voxel_feats + point_to_voxel when both are set) takes the fused per-point output.
    out.point_feats = out_feats;
  } else {
    out.voxel_feats = out_feats;
    out.point_feats = out_feats.index_select(0, view.inverse);
  }
  if (head) {
    count_linear(out_feats.size(0), out_feats.size(1), u.num_classes());
    at::Tensor l = head(out_feats);
    if (on_points) {
      out.logits = l;
    } else {
      out.voxel_logits = l;
      out.logits = l.index_select(0, view.inverse);
    }
  }
  return out;
}

}  // namespace limoe::backbones

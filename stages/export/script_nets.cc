// Emitters: each mirrors one native forward (backbones/*.cc, stages/common/moe_layer.cc) line by line, so
// the exported logits equal the native ones; where a native step depends on the data (kernel
// maps, voxel counts, frustum ids) the script computes it with the same op at run time.
#include "stages/export/script_nets.h"

#include <torch/torch.h>

#include <cmath>
#include <map>
#include <stdexcept>

#include "backbones/dense_modules.h"
#include "backbones/frnet.h"
#include "backbones/minkunet.h"
#include "backbones/sparse_modules.h"
#include "backbones/spvcnn.h"

namespace limoe::stages {
namespace {

namespace bb = limoe::backbones;

std::string str(int64_t v) { return std::to_string(v); }

[[noreturn]] void unsupported(const std::string& what, const std::string& where) {
  throw std::runtime_error("export: " + where + ": " + what + " is not supported by the exporter");
}

// The child `name` of `m` as T, or a clear error.
template <typename T>
std::shared_ptr<T> child(torch::nn::Module& m, const std::string& name, const std::string& where) {
  for (const auto& item : m.named_children()) {
    if (item.key() == name) {
      auto p = std::dynamic_pointer_cast<T>(item.value());
      if (!p) unsupported("a child \"" + name + "\" of type " + item.value()->name(), where);
      return p;
    }
  }
  throw std::runtime_error("export: " + where + ": no child module \"" + name + "\"");
}

std::vector<std::pair<std::string, std::shared_ptr<torch::nn::Module>>> children(torch::nn::Module& m) {
  std::vector<std::pair<std::string, std::shared_ptr<torch::nn::Module>>> out;
  for (const auto& item : m.named_children()) out.emplace_back(item.key(), item.value());
  return out;
}

// `x` in the dtype of the layer that reads it, in a model with bf16 layers: bf16 (ScalarType 15)
// for a bf16 weight, float32 for the fp32 ones (heads, FRNet's point layers) and the
// float32-only ops. An fp32 model's code is left as it was.
std::string in_dtype_of(const ScriptWriter& w, const at::Tensor& weight, const std::string& x) {
  if (!w.mixed_precision()) return x;
  return x + (weight.scalar_type() == at::kBFloat16 ? ".to(15)" : ".float()");
}
std::string as_float(const ScriptWriter& w, const std::string& x) { return w.mixed_precision() ? x + ".float()" : x; }

// torch::nn::BatchNorm{1,2}d in eval mode (running statistics).
template <typename BN>
std::string emit_bn(ScriptWriter& w, BN& bn, const std::string& x, const std::string& prefix) {
  const std::string wt = w.weight(bn.weight, prefix + ".weight");
  const std::string bs = w.weight(bn.bias, prefix + ".bias");
  const std::string rm = w.buffer(bn.running_mean, prefix + ".running_mean");
  const std::string rv = w.buffer(bn.running_var, prefix + ".running_var");
  if (rm == "None" || rv == "None") unsupported("BatchNorm without running statistics", prefix);
  return w.assign("h", "torch.batch_norm(" + x + ", " + wt + ", " + bs + ", " + rm + ", " + rv +
                           ", False, 0.0, " + script_float(bn.options.eps()) + ", False)");
}

// ---------------------------------------------------------------- sparse (MinkUNet, SPVCNN)

struct SparseVar {
  std::string feats;  // [M, C] variable
  int64_t stride = 1;
};

// The generation-time mirror of backbones::CoordinateCache: which coordinate levels and kernel
// maps the script has already computed, and in which variables.
class SparseScope {
 public:
  SparseScope(ScriptWriter& w, const std::string& coords1) : w_(w) { coords_[1] = coords1; }

  const std::string& coords(int64_t tensor_stride) const {
    auto it = coords_.find(tensor_stride);
    if (it == coords_.end())
      throw std::runtime_error("export: no coordinates at tensor stride " + str(tensor_stride));
    return it->second;
  }

  SparseVar conv(bb::SparseConv3dImpl& c, const SparseVar& x, const std::string& prefix) {
    const auto& o = c.options;
    if (o.kernel() == 1 && o.stride() == 1) {
      const std::string wt = w_.weight(c.weight[0], prefix + ".weight");
      return {w_.assign("x", "torch.mm(" + in_dtype_of(w_, c.weight, x.feats) + ", " + wt + ")"), x.stride};
    }
    bb::KernelMapKey key{x.stride, o.kernel(), o.stride(), o.dilation(), o.transposed()};
    const MapVars& m = kernel_map(key);
    const std::string wt = w_.weight(c.weight, prefix + ".weight");
    SparseVar y;
    y.feats = w_.assign("x", "ops.limoe.sparse_conv3d_mapped(" + in_dtype_of(w_, c.weight, x.feats) + ", " + wt + ", " + m.in +
                                 ", " + m.out + ", " + m.counts + ", " + m.num_out + ")");
    if (o.stride() == 1) y.stride = x.stride;
    else if (!o.transposed()) y.stride = x.stride * o.stride();
    else y.stride = x.stride / o.stride();
    return y;
  }

  std::string size(const SparseVar& x) const { return x.feats + ".size(0)"; }

 private:
  struct MapVars {
    std::string in, out, counts, num_out;
  };

  const MapVars& kernel_map(const bb::KernelMapKey& key) {
    auto it = maps_.find(key);
    if (it != maps_.end()) return it->second;
    MapVars m;
    const std::string args = str(key.kernel) + ", " + str(key.stride) + ", " + str(key.dilation);
    if (!key.transposed) {
      const std::string co = w_.fresh("km_coords");
      m.in = w_.fresh("km_in");
      m.out = w_.fresh("km_out");
      m.counts = w_.fresh("km_counts");
      w_.line(co + ", " + m.in + ", " + m.out + ", " + m.counts + " = ops.limoe.build_kernel_map(" +
              coords(key.tensor_stride) + ", " + args + ", False, None)");
      if (key.stride > 1) coords_.emplace(key.tensor_stride * key.stride, co);
      m.num_out = w_.assign("km_n", co + ".size(0)");
    } else {
      if (key.tensor_stride % key.stride != 0)
        throw std::runtime_error("export: transposed conv stride does not divide the tensor stride");
      const int64_t fine_stride = key.tensor_stride / key.stride;
      const std::string& fine = coords(fine_stride);
      auto dit = maps_.find(bb::KernelMapKey{fine_stride, key.kernel, key.stride, key.dilation, false});
      if (dit != maps_.end()) {
        // The down conv's pairs with input and output swapped (ops::reverse without the re-sort:
        // sparse_conv3d_mapped accepts pairs in any order within an offset).
        m.in = dit->second.out;
        m.out = dit->second.in;
        m.counts = dit->second.counts;
      } else {
        const std::string co = w_.fresh("km_coords");
        m.in = w_.fresh("km_in");
        m.out = w_.fresh("km_out");
        m.counts = w_.fresh("km_counts");
        w_.line(co + ", " + m.in + ", " + m.out + ", " + m.counts + " = ops.limoe.build_kernel_map(" +
                coords(key.tensor_stride) + ", " + args + ", True, " + fine + ")");
      }
      m.num_out = w_.assign("km_n", fine + ".size(0)");
    }
    return maps_.emplace(key, m).first->second;
  }

  ScriptWriter& w_;
  std::map<int64_t, std::string> coords_;
  std::map<bb::KernelMapKey, MapVars> maps_;
};

SparseVar with_feats(const SparseVar& x, const std::string& feats) { return {feats, x.stride}; }

SparseVar emit_sparse_bn(ScriptWriter& w, bb::SparseBatchNormImpl& bn, const SparseVar& x,
                         const std::string& prefix) {
  return with_feats(x, emit_bn(w, *bn.bn, x.feats, prefix + ".bn"));
}

SparseVar emit_sparse_module(ScriptWriter& w, SparseScope& sc, torch::nn::Module& m,
                             const SparseVar& x, const std::string& prefix);

SparseVar emit_conv_block(ScriptWriter& w, SparseScope& sc, bb::SparseConvBlockImpl& b,
                          const SparseVar& x, const std::string& prefix) {
  SparseVar y = sc.conv(*b.conv, x, prefix + ".conv");
  y = emit_sparse_bn(w, *b.norm, y, prefix + ".norm");
  return with_feats(y, w.assign("x", "torch.relu(" + y.feats + ")"));
}

SparseVar emit_basic_block(ScriptWriter& w, SparseScope& sc, bb::SparseBasicBlockImpl& b,
                           const SparseVar& x, const std::string& prefix) {
  SparseVar h = emit_sparse_bn(w, *b.bn1, sc.conv(*b.conv1, x, prefix + ".conv1"), prefix + ".bn1");
  h = with_feats(h, w.assign("x", "torch.relu(" + h.feats + ")"));
  h = emit_sparse_bn(w, *b.bn2, sc.conv(*b.conv2, h, prefix + ".conv2"), prefix + ".bn2");
  std::string identity = x.feats;
  if (b.down_conv) {
    identity = emit_sparse_bn(w, *b.down_bn, sc.conv(*b.down_conv, x, prefix + ".down_conv"),
                              prefix + ".down_bn")
                   .feats;
  }
  return with_feats(h, w.assign("x", "torch.relu(" + h.feats + " + " + identity + ")"));
}

SparseVar emit_sparse_module(ScriptWriter& w, SparseScope& sc, torch::nn::Module& m,
                             const SparseVar& x, const std::string& prefix) {
  if (auto* b = dynamic_cast<bb::SparseConvBlockImpl*>(&m)) return emit_conv_block(w, sc, *b, x, prefix);
  if (auto* b = dynamic_cast<bb::SparseBasicBlockImpl*>(&m)) return emit_basic_block(w, sc, *b, x, prefix);
  if (auto* s = dynamic_cast<bb::SparseSequentialImpl*>(&m)) {
    SparseVar y = x;
    for (auto& [name, c] : children(*s)) y = emit_sparse_module(w, sc, *c, y, prefix + "." + name);
    return y;
  }
  if (auto* c = dynamic_cast<bb::SparseConv3dImpl*>(&m)) return sc.conv(*c, x, prefix);
  if (auto* n = dynamic_cast<bb::SparseBatchNormImpl*>(&m)) return emit_sparse_bn(w, *n, x, prefix);
  if (dynamic_cast<bb::SparseReLUImpl*>(&m)) return with_feats(x, w.assign("x", "torch.relu(" + x.feats + ")"));
  unsupported("a sparse module of type " + m.name(), prefix);
}

// The voxel view of backbones/voxel_view.cc for one scan.
struct VoxelVars {
  std::string coords;     // [M, 4] int32
  std::string inverse;    // [P] int64
  std::string feats;      // [M, C]
  std::string positions;  // [P, 3] (only when asked for)
};

VoxelVars emit_voxel_view(ScriptWriter& w, int64_t in_channels, const bb::VoxelViewOptions& o,
                          bool want_positions, const std::string& prefix) {
  o.validate(prefix + ".voxel");
  VoxelVars v;
  const std::string xyz = w.assign("xyz", "points[:, 0:3]");
  std::string metric;
  if (o.type == "cubic") {
    metric = w.assign("metric", xyz + ".contiguous()");
  } else {
    const std::string x = w.assign("px", "torch.select(" + xyz + ", 1, 0)");
    const std::string y = w.assign("py", "torch.select(" + xyz + ", 1, 1)");
    const std::string z = w.assign("pz", "torch.select(" + xyz + ", 1, 2)");
    const std::string rho = w.assign("rho", "torch.sqrt(" + x + " * " + x + " + " + y + " * " + y + ")");
    const std::string phi = w.assign("phi", "torch.atan2(" + y + ", " + x + ") * " + script_float(180.0 / M_PI));
    metric = w.assign("metric", "torch.stack([" + rho + ", " + phi + ", " + z + "], 1).contiguous()");
  }
  std::array<double, 3> divide_by = o.size;
  std::string size_buf;
  if (o.quantize == "round" || want_positions)
    size_buf = w.buffer(at::tensor({o.size[0], o.size[1], o.size[2]}, at::kDouble).to(at::kFloat), prefix + ".voxel_size");
  if (o.quantize == "round") {  // float32 divide, ties to even (backbones/voxel_view.cc)
    metric = w.assign("metric_q", "torch.round(" + metric + " / " + size_buf + ").contiguous()");
    divide_by = {1.0, 1.0, 1.0};
  }
  const std::string raw = w.fresh("vox_raw");
  v.inverse = w.fresh("vox_inverse");
  w.line(raw + ", " + v.inverse + " = ops.limoe.voxelize(" + metric + ", batch, [" +
         script_float(divide_by[0]) + ", " + script_float(divide_by[1]) + ", " + script_float(divide_by[2]) + "])");
  const std::string c64 = w.assign("vox_c64", raw + ".long()");
  // One scan: the per-scan minimum is the minimum over all voxels.
  const std::string mins = w.assign("vox_min", "torch.amin(" + c64 + "[:, 1:4], [0])");
  v.coords = w.assign("vox_coords", "torch.cat([" + c64 + "[:, 0:1], " + c64 + "[:, 1:4] - " + mins +
                                        ".unsqueeze(0)], 1).int().contiguous()");
  if (want_positions) {
    const std::string scaled = o.quantize == "round" ? metric : "(" + metric + " / " + size_buf + ")";
    v.positions = w.assign("vox_pos", "(" + scaled + " - " + mins + ".float().unsqueeze(0)).contiguous()");
  }
  const std::string m = w.assign("vox_m", raw + ".size(0)");
  const std::string feats = w.assign("vox_in", "points[:, 0:" + str(in_channels) + "].contiguous()");
  if (o.feature == "mean") {
    v.feats = w.assign("vox_feats", "ops.limoe.scatter_reduce(" + feats + ", " + v.inverse + ", " + m + ", \"mean\")");
  } else {
    const std::string order = w.fresh("vox_order");
    w.line("_" + order + ", " + order + " = torch.sort(" + v.inverse + ", stable=True, dim=0, descending=False)");
    const std::string sorted = w.assign("vox_sorted", v.inverse + ".index_select(0, " + order + ")");
    const std::string head = w.assign("vox_head", "torch.cat([torch.ones([1], dtype=11), " + sorted +
                                                      "[1:] != " + sorted + "[:-1]], 0)");
    const std::string first = w.assign("vox_first", order + ".masked_select(" + head + ")");
    v.feats = w.assign("vox_feats", feats + ".index_select(0, " + first + ")");
  }
  return v;
}

struct UNetParts {
  std::shared_ptr<bb::SparseSequentialImpl> stem;
  std::vector<std::shared_ptr<bb::SparseSequentialImpl>> encoder;
  std::vector<std::shared_ptr<bb::UNetDecoderLevelImpl>> decoder;
};

UNetParts unet_parts(torch::nn::Module& net, const std::string& prefix) {
  UNetParts p;
  p.stem = child<bb::SparseSequentialImpl>(net, "stem", prefix);
  auto enc = child<torch::nn::ModuleListImpl>(net, "encoder", prefix);
  for (auto& [name, c] : children(*enc)) {
    auto s = std::dynamic_pointer_cast<bb::SparseSequentialImpl>(c);
    if (!s) unsupported("an encoder level of type " + c->name(), prefix + ".encoder." + name);
    p.encoder.push_back(s);
  }
  auto dec = child<torch::nn::ModuleListImpl>(net, "decoder", prefix);
  for (auto& [name, c] : children(*dec)) {
    auto d = std::dynamic_pointer_cast<bb::UNetDecoderLevelImpl>(c);
    if (!d) unsupported("a decoder level of type " + c->name(), prefix + ".decoder." + name);
    p.decoder.push_back(d);
  }
  if (p.encoder.size() != p.decoder.size())
    throw std::runtime_error("export: " + prefix + ": encoder and decoder levels differ in number");
  return p;
}

SparseVar emit_decoder_level(ScriptWriter& w, SparseScope& sc, bb::UNetDecoderLevelImpl& level,
                             const SparseVar& x, const SparseVar& lateral, const std::string& prefix) {
  SparseVar y = emit_conv_block(w, sc, *level.up, x, prefix + ".up");
  if (y.stride != lateral.stride)
    throw std::runtime_error("export: " + prefix + ": decoder level and skip differ in stride");
  y = with_feats(y, w.assign("x", "torch.cat([" + y.feats + ", " + lateral.feats + "], 1)"));
  return emit_sparse_module(w, sc, *level.blocks, y, prefix + ".blocks");
}

ScriptedNet emit_minkunet(ScriptWriter& w, bb::MinkUNetImpl& net, const std::string& prefix,
                          bool want_logits) {
  const bb::MinkUNetOptions& o = net.options;
  VoxelVars view = emit_voxel_view(w, o.in_channels(), o.voxel(), false, prefix);
  SparseScope sc(w, view.coords);
  UNetParts parts = unet_parts(net, prefix);
  SparseVar x{view.feats, 1};
  x = emit_sparse_module(w, sc, *parts.stem, x, prefix + ".stem");
  std::vector<SparseVar> laterals{x};
  for (size_t l = 0; l < parts.encoder.size(); ++l) {
    x = emit_sparse_module(w, sc, *parts.encoder[l], x, prefix + ".encoder." + str(static_cast<int64_t>(l)));
    laterals.push_back(x);
  }
  const size_t levels = parts.encoder.size();
  for (size_t l = 0; l < levels; ++l)
    x = emit_decoder_level(w, sc, *parts.decoder[l], x, laterals[levels - 1 - l],
                           prefix + ".decoder." + str(static_cast<int64_t>(l)));
  ScriptedNet out;
  out.point_feats = w.assign("point_feats", as_float(w, x.feats) + ".index_select(0, " + view.inverse + ")");
  if (want_logits) {
    if (!net.head) throw std::runtime_error("export: " + prefix + ": the net has no head (num_classes = 0)");
    const std::string vl = emit_linear(w, *net.head, x.feats, prefix + ".head");
    out.logits = w.assign("logits", vl + ".index_select(0, " + view.inverse + ")");
  }
  return out;
}

// SPVCNN's point side (backbones/spvcnn.cc PointTensor) as variables.
struct PointVars {
  std::string feats, positions, base, batch;
  bool base_is_voxels = false;  // base is the stride-1 voxel coordinates themselves
  std::string inverse;          // point -> stride-1 voxel, for the points branch
};

// backbones::linear_inference: limoe.dense_linear on the parts (float32 result); an fp32 layer's
// parts are made float32 first, as natively.
std::string emit_linear_inference(ScriptWriter& w, torch::nn::LinearImpl& linear, const std::vector<std::string>& parts,
                                  const std::string& prefix) {
  const bool bf16 = linear.weight.scalar_type() == at::kBFloat16;
  std::string list;
  for (const auto& x : parts) list += (list.empty() ? "" : ", ") + (bf16 ? x : as_float(w, x));
  return w.assign("h", "ops.limoe.dense_linear([" + list + "], " + w.weight(linear.weight, prefix + ".weight") + ", " +
                           w.weight(linear.bias, prefix + ".bias") + ")");
}

std::string emit_seq_mlp(ScriptWriter& w, torch::nn::Module& mlp, const std::string& x,
                         const std::string& prefix) {
  std::string h = x;
  for (auto& [name, c] : children(mlp)) {
    const std::string p = prefix + "." + name;
    if (auto* lin = dynamic_cast<torch::nn::LinearImpl*>(c.get())) h = emit_linear_inference(w, *lin, {h}, p);
    else if (auto* bn = dynamic_cast<torch::nn::BatchNorm1dImpl*>(c.get())) h = emit_bn(w, *bn, h, p);
    else if (dynamic_cast<torch::nn::ReLUImpl*>(c.get())) h = w.assign("h", "torch.relu(" + h + ")");
    else unsupported("a point-MLP layer of type " + c->name(), p);
  }
  return h;
}

ScriptedNet emit_spvcnn(ScriptWriter& w, bb::SPVCNNImpl& net, const std::string& prefix, bool want_logits) {
  const bb::MinkUNetOptions& u = net.options.unet();
  const bool on_points = net.options.point_branch() == "points";
  VoxelVars view = emit_voxel_view(w, u.in_channels(), u.voxel(), on_points, prefix);
  SparseScope sc(w, view.coords);
  UNetParts parts = unet_parts(net, prefix);
  if (parts.encoder.size() < 3) unsupported("an SPVCNN with fewer than 3 levels", prefix);
  std::vector<std::shared_ptr<torch::nn::Module>> mlps;
  for (auto& [name, c] : children(*net.point_transforms)) mlps.push_back(c);
  if (mlps.size() != 3) unsupported("point_transforms with other than 3 MLPs", prefix);

  PointVars z;
  if (on_points) {
    z.positions = view.positions;
    z.base = w.assign("pt_base", view.coords + ".index_select(0, " + view.inverse + ")");
    z.batch = "batch";
    z.inverse = view.inverse;
  } else {
    z.positions = w.assign("pt_pos", view.coords + "[:, 1:4].float().contiguous()");
    z.base = view.coords;
    z.batch = w.assign("pt_batch", view.coords + "[:, 0].long()");
    z.base_is_voxels = true;
  }
  auto voxel_to_point = [&](const SparseVar& x) {
    std::string pos = z.positions;
    if (x.stride != 1) pos = w.assign("pt_pos_s", z.positions + " / " + script_float(static_cast<double>(x.stride)));
    return w.assign("pt_feats", "ops.limoe.devoxelize(" + as_float(w, x.feats) + ", " + sc.coords(x.stride) + ", " +
                                    pos + ".contiguous(), " + z.batch + ")");
  };
  auto point_rows = [&](const SparseVar& x) -> std::string {
    if (x.stride == 1) {
      if (z.base_is_voxels) return w.assign("pt_rows", "torch.arange(" + sc.size(x) + ", dtype=4)");
      return z.inverse;  // the exact lookup of each point's own voxel
    }
    const std::string q = w.assign("pt_query", "torch.cat([" + z.base + "[:, 0:1], torch.div(" + z.base +
                                                   "[:, 1:4], " + str(x.stride) + ", rounding_mode=\"floor\")], 1)");
    const std::string rows = w.assign("pt_rows", "self._lookup_coords(" + q + ", " + sc.coords(x.stride) + ")");
    w.line("if " + rows + ".numel() > 0 and int(" + rows + ".min()) < 0:");
    w.indent();
    w.line("raise RuntimeError(\"SPVCNN: a point has no voxel at tensor stride " + str(x.stride) + "\")");
    w.dedent();
    return rows;
  };
  auto point_to_voxel = [&](const SparseVar& x) {
    const std::string rows = point_rows(x);
    return with_feats(x, w.assign("x", "ops.limoe.scatter_reduce(" + z.feats + ", " + rows + ", " +
                                           sc.size(x) + ", \"mean\")"));
  };
  auto fuse = [&](const SparseVar& v, size_t t) {
    const std::string f = voxel_to_point(v);
    const std::string g = emit_seq_mlp(w, *mlps[t], z.feats, prefix + ".point_transforms." + str(static_cast<int64_t>(t)));
    return w.assign("pt_feats", f + " + " + g);
  };

  SparseVar x{view.feats, 1};
  x = emit_sparse_module(w, sc, *parts.stem, x, prefix + ".stem");
  z.feats = voxel_to_point(x);
  x = point_to_voxel(x);
  std::vector<SparseVar> laterals{x};
  for (size_t l = 0; l < parts.encoder.size(); ++l) {
    x = emit_sparse_module(w, sc, *parts.encoder[l], x, prefix + ".encoder." + str(static_cast<int64_t>(l)));
    laterals.push_back(x);
  }
  z.feats = fuse(x, 0);
  x = point_to_voxel(x);  // dropout is the identity in eval
  const size_t levels = parts.encoder.size();
  for (size_t l = 0; l < levels; ++l) {
    x = emit_decoder_level(w, sc, *parts.decoder[l], x, laterals[levels - 1 - l],
                           prefix + ".decoder." + str(static_cast<int64_t>(l)));
    if (l == 1) {
      z.feats = fuse(x, 1);
      x = point_to_voxel(x);
    }
  }
  const std::string out_feats = fuse(x, 2);
  ScriptedNet out;
  out.point_feats = on_points ? out_feats : w.assign("point_feats", out_feats + ".index_select(0, " + view.inverse + ")");
  if (want_logits) {
    if (!net.head) throw std::runtime_error("export: " + prefix + ": the net has no head (num_classes = 0)");
    const std::string l = emit_linear(w, *net.head, out_feats, prefix + ".head");
    out.logits = on_points ? l : w.assign("logits", l + ".index_select(0, " + view.inverse + ")");
  }
  return out;
}

// ---------------------------------------------------------------- FRNet

std::string act_call(bb::Act act, const std::string& x) {
  switch (act) {
    case bb::Act::kReLU: return "torch.relu(" + x + ")";
    case bb::Act::kHSwish: return "torch.hardswish(" + x + ")";
    case bb::Act::kSigmoid: return "torch.sigmoid(" + x + ")";
    case bb::Act::kNone: break;
  }
  return x;
}

std::string ints2(const torch::ExpandingArray<2>& a) {
  return "[" + str(a->at(0)) + ", " + str(a->at(1)) + "]";
}

std::string emit_conv_bn2d(ScriptWriter& w, bb::ConvBn2dImpl& m, const std::string& x, const std::string& prefix) {
  const auto& o = m.conv->options;
  if (o.groups() != 1 || !c10::get_if<torch::enumtype::kZeros>(&o.padding_mode()))
    unsupported("a grouped or non-zero-padded conv", prefix + ".conv");
  const auto* pad = c10::get_if<torch::ExpandingArray<2>>(&o.padding());
  if (!pad) unsupported("a conv with string padding", prefix + ".conv");
  const std::string wt = w.weight(m.conv->weight, prefix + ".conv.weight");
  const std::string bs = w.weight(m.conv->bias, prefix + ".conv.bias");
  const std::string y = w.assign("img", "torch.conv2d(" + in_dtype_of(w, m.conv->weight, x) + ", " + wt + ", " + bs + ", " + ints2(o.stride()) +
                                            ", " + ints2(*pad) + ", " + ints2(o.dilation()) + ", 1)");
  const std::string n = emit_bn(w, *m.bn, y, prefix + ".bn");
  if (m.act == bb::Act::kNone) return n;
  return w.assign("img", act_call(m.act, n));
}

std::string emit_basic_block2d(ScriptWriter& w, bb::BasicBlock2dImpl& b, const std::string& x,
                               const std::string& prefix) {
  std::string y = emit_conv_bn2d(w, *b.conv1, x, prefix + ".conv1");
  y = emit_conv_bn2d(w, *b.conv2, y, prefix + ".conv2");
  const std::string identity = b.downsample ? emit_conv_bn2d(w, *b.downsample, x, prefix + ".downsample") : x;
  return w.assign("img", "torch.hardswish(" + y + " + " + identity + ")");
}

// PointLayerImpl::forward_parts in inference: limoe.dense_linear on the parts (float32 result).
std::string emit_point_layer_parts(ScriptWriter& w, bb::PointLayerImpl& p, const std::vector<std::string>& parts,
                                   const std::string& prefix) {
  std::string y = emit_linear_inference(w, *p.linear, parts, prefix + ".linear");
  if (p.bn) y = emit_bn(w, *p.bn, y, prefix + ".bn");
  if (p.relu) y = w.assign("h", "torch.relu(" + y + ")");
  return y;
}

std::string emit_point_layer(ScriptWriter& w, bb::PointLayerImpl& p, const std::string& x, const std::string& prefix) {
  return emit_point_layer_parts(w, p, {x}, prefix);
}

template <typename T>
std::shared_ptr<T> at_index(torch::nn::ModuleListImpl& list, size_t i, const std::string& prefix) {
  auto p = std::dynamic_pointer_cast<T>(list.ptr(i));
  if (!p) unsupported("a layer of type " + list.ptr(i)->name(), prefix + "." + str(static_cast<int64_t>(i)));
  return p;
}

struct PixelVars {
  std::string index, h, w;
};

ScriptedNet emit_frnet(ScriptWriter& w, bb::FRNetImpl& net, const std::string& prefix, bool want_logits) {
  const bb::FRNetOptions& o = net.options;
  const bb::RangeViewOptions& rv = o.range();
  const std::string H = str(rv.height), W = str(rv.width);
  const std::string fov = script_float(rv.fov_up) + ", " + script_float(rv.fov_down);
  // As FRNetImpl::forward: RangeInterpolation first (its points are cut off the outputs).
  const std::string num_input = w.assign("num_input", "points.size(0)");
  std::string pts = "points", bt = "batch";
  if (rv.interpolate_width > 0) {
    pts = w.fresh("fr_points");
    bt = w.fresh("fr_batch");
    w.line(pts + ", " + bt + " = ops.limoe.range_interpolate(points[:, 0:" + str(o.in_channels()) + "].contiguous(), batch, " +
           H + ", " + str(rv.interpolate_width) + ", " + fov + ")");
  }
  const std::string xyz = w.assign("xyz", pts + "[:, 0:3].contiguous()");
  const std::string rows = w.fresh("rows"), cols = w.fresh("cols"), depth = w.fresh("depth");
  if (rv.projection == "upstream") {
    w.line(rows + ", " + cols + " = ops.limoe.frnet_project(" + xyz + ", " + H + ", " + W + ", " + fov + ")");
    w.line(depth + " = torch.norm(" + xyz + ", 2, [1])");
  } else {
    w.line(rows + ", " + cols + ", " + depth + " = ops.limoe.range_project(" + xyz + ", " + H + ", " + W + ", " + fov + ")");
  }
  auto pixel_index = [&](int64_t stride, const std::string& h, const std::string& wd) {
    PixelVars p{"", h, wd};
    const std::string r = stride == 1 ? rows : w.assign("pr", "torch.div(" + rows + ", " + str(stride) + ", rounding_mode=\"floor\")");
    const std::string c = stride == 1 ? cols : w.assign("pc", "torch.div(" + cols + ", " + str(stride) + ", rounding_mode=\"floor\")");
    p.index = w.assign("pix", "(" + bt + " * " + h + " + " + r + ") * " + wd + " + " + c);
    return p;
  };
  auto pixel_to_point = [&](const std::string& map, const PixelVars& p) {
    return w.assign("h", map + ".permute([0, 2, 3, 1]).reshape([" + map + ".size(0) * " + p.h + " * " + p.w +
                             ", " + map + ".size(1)]).index_select(0, " + p.index + ")");
  };
  auto point_to_pixel = [&](const std::string& feats, const PixelVars& p) {
    const std::string flat = w.assign("flat", "ops.limoe.scatter_reduce(" + feats + ", " + p.index + ", " + p.h +
                                                  " * " + p.w + ", \"max\")");
    return w.assign("img", flat + ".view([1, " + p.h + ", " + p.w + ", " + feats + ".size(1)]).permute([0, 3, 1, 2]).contiguous()");
  };

  PixelVars full = pixel_index(1, H, W);
  const std::string fids = w.fresh("frustum_ids"), inv = w.fresh("frustum_inverse");
  w.line(fids + ", " + inv + ", _counts = torch._unique2(" + full.index + ", True, True, False)");
  const std::string nf = w.assign("num_frustums", fids + ".size(0)");
  const std::string centre = w.assign("centre", "ops.limoe.scatter_reduce(" + xyz + ", " + inv + ", " + nf + ", \"mean\")");
  std::string f = w.assign("h", "torch.cat([" + pts + "[:, 0:" + str(o.in_channels()) + "], " + depth + ".unsqueeze(1), " +
                                    xyz + " - " + centre + ".index_select(0, " + inv + ")], 1)");
  f = emit_bn(w, *net.pre_norm, f, prefix + ".pre_norm");
  std::vector<std::string> enc_feats;
  for (size_t i = 0; i < net.encoder_mlp->size(); ++i) {
    f = emit_point_layer(w, *at_index<bb::PointLayerImpl>(*net.encoder_mlp, i, prefix + ".encoder_mlp"), f,
                         prefix + ".encoder_mlp." + str(static_cast<int64_t>(i)));
    enc_feats.push_back(f);
  }
  const std::string pooled = w.assign("h", "ops.limoe.scatter_reduce(" + f + ", " + inv + ", " + nf + ", \"max\")");
  const std::string frustum = emit_point_layer(w, *net.compression, pooled, prefix + ".compression");
  std::string x = w.assign("img", "torch.zeros([" + H + " * " + W + ", " + frustum + ".size(1)]).index_copy(0, " + fids +
                                      ", " + frustum + ").view([1, " + H + ", " + W + ", " + frustum +
                                      ".size(1)]).permute([0, 3, 1, 2]).contiguous()");
  for (size_t i = 0; i < net.stem->size(); ++i)
    x = emit_conv_bn2d(w, *at_index<bb::ConvBn2dImpl>(*net.stem, i, prefix + ".stem"), x,
                       prefix + ".stem." + str(static_cast<int64_t>(i)));
  std::string point = emit_point_layer_parts(w, *net.point_stem, {pixel_to_point(x, full), enc_feats.back()},
                                             prefix + ".point_stem");
  x = emit_conv_bn2d(w, *net.fusion_stem, w.assign("img", "torch.cat([" + point_to_pixel(point, full) + ", " + x + "], 1)"),
                     prefix + ".fusion_stem");
  std::vector<std::string> maps{x}, points{point};
  int64_t stride = 1;
  for (size_t s = 0; s < net.stages->size(); ++s) {
    const std::string sp = prefix + ".stages." + str(static_cast<int64_t>(s));
    auto stage = at_index<torch::nn::ModuleListImpl>(*net.stages, s, prefix + ".stages");
    for (size_t k = 0; k < stage->size(); ++k)
      x = emit_basic_block2d(w, *at_index<bb::BasicBlock2dImpl>(*stage, k, sp), x, sp + "." + str(static_cast<int64_t>(k)));
    stride *= o.stage_strides()[s];
    PixelVars pix = pixel_index(stride, w.assign("mh", x + ".size(2)"), w.assign("mw", x + ".size(3)"));
    const std::string ss = "." + str(static_cast<int64_t>(s));
    point = emit_point_layer_parts(w, *at_index<bb::PointLayerImpl>(*net.point_fusion, s, prefix + ".point_fusion"),
                                   {pixel_to_point(x, pix), point}, prefix + ".point_fusion" + ss);
    const std::string fused = emit_conv_bn2d(
        w, *at_index<bb::ConvBn2dImpl>(*net.pixel_fusion, s, prefix + ".pixel_fusion"),
        w.assign("img", "torch.cat([" + point_to_pixel(point, pix) + ", " + x + "], 1)"), prefix + ".pixel_fusion" + ss);
    auto att = at_index<torch::nn::ModuleListImpl>(*net.attention, s, prefix + ".attention");
    const std::string ap = prefix + ".attention" + ss;
    std::string a = emit_conv_bn2d(w, *at_index<bb::ConvBn2dImpl>(*att, 0, ap), fused, ap + ".0");
    a = emit_conv_bn2d(w, *at_index<bb::ConvBn2dImpl>(*att, 1, ap), a, ap + ".1");
    x = w.assign("img", fused + " * " + a + " + " + x);
    maps.push_back(x);
    points.push_back(point);
  }
  std::string all_maps;
  for (auto& mp : maps) {
    w.line("if " + mp + ".size(2) != " + H + " or " + mp + ".size(3) != " + W + ":");
    w.indent();
    w.line(mp + " = torch.upsample_bilinear2d(" + mp + ", [" + H + ", " + W + "], True, None, None)");
    w.dedent();
    all_maps += (all_maps.empty() ? "" : ", ") + mp;
  }
  std::string fused_map = w.assign("img", "torch.cat([" + all_maps + "], 1)");
  for (size_t i = 0; i < net.fuse_layers->size(); ++i)
    fused_map = emit_conv_bn2d(w, *at_index<bb::ConvBn2dImpl>(*net.fuse_layers, i, prefix + ".fuse_layers"), fused_map,
                               prefix + ".fuse_layers." + str(static_cast<int64_t>(i)));
  std::string point_out =
      emit_point_layer_parts(w, *at_index<bb::PointLayerImpl>(*net.point_fuse_layers, 0, prefix + ".point_fuse_layers"),
                             points, prefix + ".point_fuse_layers.0");
  for (size_t i = 1; i < net.point_fuse_layers->size(); ++i)
    point_out = emit_point_layer(w, *at_index<bb::PointLayerImpl>(*net.point_fuse_layers, i, prefix + ".point_fuse_layers"),
                                 point_out, prefix + ".point_fuse_layers." + str(static_cast<int64_t>(i)));
  ScriptedNet out;
  out.point_feats = rv.interpolate_width > 0 ? w.assign("h", point_out + "[0:" + num_input + "]") : point_out;
  if (want_logits) {
    if (!net.decode_head) throw std::runtime_error("export: " + prefix + ": the net has no head (num_classes = 0)");
    std::string h = pixel_to_point(fused_map, full);
    const size_t layers = net.decode_head->size() - 1;
    for (size_t i = 0; i < layers; ++i) {
      h = emit_point_layer(w, *at_index<bb::PointLayerImpl>(*net.decode_head, i, prefix + ".decode_head"), h,
                           prefix + ".decode_head." + str(static_cast<int64_t>(i)));
      h = w.assign("h", h + " + " + (i == 0 ? point_out : enc_feats[enc_feats.size() - 1 - i]));
    }
    out.logits = emit_linear(w, *at_index<torch::nn::LinearImpl>(*net.decode_head, layers, prefix + ".decode_head"), h,
                             prefix + ".decode_head." + str(static_cast<int64_t>(layers)));
    if (rv.interpolate_width > 0) out.logits = w.assign("logits", out.logits + "[0:" + num_input + "]");
  }
  return out;
}

}  // namespace

std::string script_helper_methods() {
  // backbones::lookup_coords: rows of `query` in `table` by packed sorted keys, -1 when absent.
  return R"(def _lookup_coords(self, query: Tensor, table: Tensor) -> Tensor:
    if query.size(0) == 0:
        return torch.zeros([0], dtype=4)
    if table.size(0) == 0:
        return torch.full([query.size(0)], -1, dtype=4)
    q = query.long()
    t = table.long()
    both = torch.cat([q, t], 0)
    if int(both.min()) < 0:
        raise RuntimeError("lookup_coords: coordinates must be >= 0")
    mx = torch.amax(both, [0]) + 1
    m1 = int(mx[1])
    m2 = int(mx[2])
    m3 = int(mx[3])
    tk = ((t[:, 0] * m1 + t[:, 1]) * m2 + t[:, 2]) * m3 + t[:, 3]
    qk = ((q[:, 0] * m1 + q[:, 1]) * m2 + q[:, 2]) * m3 + q[:, 3]
    sk, order = torch.sort(tk)
    pos = torch.searchsorted(sk, qk).clamp_max(sk.size(0) - 1)
    found = sk.index_select(0, pos).eq(qk)
    return torch.where(found, order.index_select(0, pos), torch.full_like(pos, -1))
)";
}

void emit_input_checks(ScriptWriter& w) {
  w.line("if points.dim() != 2 or points.size(1) < 4:");
  w.line("    raise RuntimeError(\"limoe exported model: points must be [N, 4] float32 (x, y, z, intensity)\")");
  w.line("if points.dtype != 6:");
  w.line("    raise RuntimeError(\"limoe exported model: points must be float32\")");
  w.line("if points.size(0) == 0:");
  w.line("    raise RuntimeError(\"limoe exported model: the scan has no points\")");
  w.line("if not bool(torch.isfinite(points).all()):");
  w.line("    raise RuntimeError(\"limoe exported model: points hold NaN or Inf values\")");
  w.line("batch = torch.zeros([points.size(0)], dtype=4)");
}

std::string emit_linear(ScriptWriter& w, torch::nn::LinearImpl& linear, const std::string& x,
                        const std::string& prefix) {
  const std::string wt = w.weight(linear.weight, prefix + ".weight");
  const std::string bs = w.weight(linear.bias, prefix + ".bias");
  return w.assign("h", "torch.linear(" + in_dtype_of(w, linear.weight, x) + ", " + wt + ", " + bs + ")");
}

ScriptedNet emit_backbone(ScriptWriter& w, backbones::Backbone& net, const std::string& prefix,
                          bool want_logits) {
  if (auto* m = dynamic_cast<bb::SPVCNNImpl*>(&net)) return emit_spvcnn(w, *m, prefix, want_logits);
  if (auto* m = dynamic_cast<bb::MinkUNetImpl*>(&net)) return emit_minkunet(w, *m, prefix, want_logits);
  if (auto* m = dynamic_cast<bb::FRNetImpl*>(&net)) return emit_frnet(w, *m, prefix, want_logits);
  unsupported("a backbone of type " + net.type_name(), prefix);
}

std::string emit_moe(ScriptWriter& w, MoELayerImpl& moe, const std::vector<std::string>& experts,
                     const std::string& prefix) {
  const MoELayerOptions& o = moe.options();
  if (static_cast<int64_t>(experts.size()) != o.num_experts())
    throw std::runtime_error("export: " + prefix + ": " + str(o.num_experts()) + " experts expected, got " +
                             str(static_cast<int64_t>(experts.size())));
  if (o.noise() && o.noise_in_eval())
    unsupported("an MoE layer with noise_in_eval = true (its eval output is random)", prefix);
  std::string list;
  for (const auto& e : experts) list += (list.empty() ? "" : ", ") + e;
  switch (o.strategy()) {
    case MixStrategy::kAdd: {
      std::string s = experts[0];
      for (size_t i = 1; i < experts.size(); ++i) s = w.assign("fused", s + " + " + experts[i]);
      return s;
    }
    case MixStrategy::kAverage:
      return w.assign("fused", "torch.stack([" + list + "], 0).mean(0)");
    case MixStrategy::kConcat:
      return emit_linear(w, *moe.fusion, w.assign("h", "torch.cat([" + list + "], 1)"), prefix + ".fusion");
    case MixStrategy::kMoE:
      break;
  }
  const std::string e = emit_linear(w, *moe.fusion, w.assign("h", "torch.cat([" + list + "], 1)"), prefix + ".fusion");
  const std::string gate = w.weight(moe.w_gate, prefix + ".w_gate");
  const std::string gates = w.assign("gates", "torch.softmax(torch.mm(" + e + ", " + gate + "), 1)");
  std::string fused = w.assign("fused", "torch.select(" + gates + ", 1, 0).unsqueeze(1) * " + experts[0]);
  for (size_t i = 1; i < experts.size(); ++i)
    fused = w.assign("fused", fused + " + torch.select(" + gates + ", 1, " + str(static_cast<int64_t>(i)) +
                                  ").unsqueeze(1) * " + experts[i]);
  return fused;
}

}  // namespace limoe::stages

// The table of upstream formats. Each rule list maps a key of our model state (module paths in
// backbones/) to the key upstream's module gives the same tensor; facts per format are in
// docs/interop.md with the upstream files they come from.
#include <stdexcept>

#include "stages/convert/upstream_format.h"

namespace limoe::stages::convert {
namespace {

constexpr Layout kKernel = Layout::kTorchsparseKernel;

// Upstream's names (format text, no trailing ".") of the children of a ConvModule (conv, norm) and
// of a basic block (conv1, norm1, conv2, norm2, downsample conv, downsample norm).
struct ConvModuleNames {
  const char* conv;
  const char* norm;
};
struct BlockNames {
  const char* conv1;
  const char* norm1;
  const char* conv2;
  const char* norm2;
  const char* down_conv;
  const char* down_norm;
};
// mmdet3d's TorchSparseConvModule (net = [conv, BN, ReLU]) and TorchSparseBasicBlock
// (net = [conv, BN, ReLU, conv, BN], downsample = [conv1x1, BN]).
constexpr ConvModuleNames kMmdet3dConvModule{"net.0", "net.1"};
constexpr BlockNames kMmdet3dBlock{"net.0", "net.1", "net.3", "net.4", "downsample.0", "downsample.1"};
// LiMoE / SuperFlow stage 1: ConvModule = {conv, norm}, block = {conv1, norm1, conv2, norm2, downsample.{conv, norm}}.
constexpr ConvModuleNames kLimoeConvModule{"conv", "norm"};
constexpr BlockNames kLimoeBlock{"conv1", "norm1", "conv2", "norm2", "downsample.conv", "downsample.norm"};

// Our SparseConvBlock (conv, norm) at `ours` (regex text ending in "\\.") as upstream's module at
// `up` (format text ending in ".").
void add_conv_module(std::vector<KeyRule>& r, const std::string& ours, const std::string& up,
                     const ConvModuleNames& n) {
  r.push_back(rule(ours + "conv\\.weight", up + n.conv + ".kernel", kKernel));
  r.push_back(rule(ours + "norm\\.bn\\.(\\w+)", up + n.norm + ".$N"));
}

// One of our SparseBasicBlocks at `ours` as upstream's block at `up`.
void add_basic_block(std::vector<KeyRule>& r, const std::string& ours, const std::string& up, const BlockNames& n) {
  r.push_back(rule(ours + "conv1\\.weight", up + n.conv1 + ".kernel", kKernel));
  r.push_back(rule(ours + "bn1\\.bn\\.(\\w+)", up + n.norm1 + ".$N"));
  r.push_back(rule(ours + "conv2\\.weight", up + n.conv2 + ".kernel", kKernel));
  r.push_back(rule(ours + "bn2\\.bn\\.(\\w+)", up + n.norm2 + ".$N"));
  r.push_back(rule(ours + "down_conv\\.weight", up + n.down_conv + ".kernel", kKernel));
  r.push_back(rule(ours + "down_bn\\.bn\\.(\\w+)", up + n.down_norm + ".$N"));
}

// "$N" in the formats above stands for the last capture group; fix the numbers per rule.
void number_groups(std::vector<KeyRule>& rules) {
  for (auto& r : rules) {
    const size_t groups = r.ours.mark_count();
    std::string& f = r.upstream;
    for (size_t p = f.find("$N"); p != std::string::npos; p = f.find("$N"))
      f.replace(p, 2, "$" + std::to_string(groups));
  }
}

// mmdet3d v1.4 MinkUNetBackbone (torchsparse): conv_input, encoder[i] = Sequential(k2s2 module,
// blocks), decoder[i] = ModuleList([transposed module, Sequential(blocks)]); decode_head.conv_seg.
std::vector<KeyRule> mmdet3d_unet_rules() {
  std::vector<KeyRule> r;
  const auto& cm = kMmdet3dConvModule;
  const auto& b = kMmdet3dBlock;
  add_conv_module(r, "backbone\\.stem\\.(\\d+)\\.", "backbone.conv_input.$1.", cm);
  add_conv_module(r, "backbone\\.encoder\\.(\\d+)\\.0\\.", "backbone.encoder.$1.0.", cm);
  add_basic_block(r, "backbone\\.encoder\\.(\\d+)\\.(\\d+)\\.", "backbone.encoder.$1.$2.", b);
  add_conv_module(r, "backbone\\.decoder\\.(\\d+)\\.up\\.", "backbone.decoder.$1.0.", cm);
  add_basic_block(r, "backbone\\.decoder\\.(\\d+)\\.blocks\\.(\\d+)\\.", "backbone.decoder.$1.1.$2.", b);
  r.push_back(rule("backbone\\.point_transforms\\.(\\d+)\\.(\\d+)\\.(\\w+)", "backbone.point_transforms.$1.$2.$3"));
  r.push_back(rule("backbone\\.head\\.(weight|bias)", "decode_head.conv_seg.$1"));
  // A fine-tuned segmentor of ours keeps its Linear classifier beside the backbone (export only).
  r.push_back(rule("head\\.(weight|bias)", "decode_head.conv_seg.$1"));
  number_groups(r);
  return r;
}

// Official FRNet (Xiangxu-0103/FRNet): our single `backbone` holds what FRNet splits into
// voxel_encoder (frustum encoder), backbone (2D stages), decode_head (FRHead) and auxiliary_head
// (frustum heads). Sequential indices skip the activations (stem = [conv, bn, act] x 3).
std::vector<KeyRule> frnet_rules() {
  std::vector<KeyRule> r;
  const std::string B = "backbone\\.";
  auto point_layer = [&](const std::string& ours, const std::string& up) {  // PointLayer = [Linear, BN(, ReLU)]
    r.push_back(rule(B + ours + "linear\\.(weight|bias)", up + "0.$N"));
    r.push_back(rule(B + ours + "bn\\.(\\w+)", up + "1.$N"));
  };
  auto conv_bn = [&](const std::string& ours, const std::string& conv, const std::string& bn) {  // ConvBn2d
    r.push_back(rule(B + ours + "conv\\.(weight|bias)", conv + "$N"));
    r.push_back(rule(B + ours + "bn\\.(\\w+)", bn + "$N"));
  };
  r.push_back(rule(B + "pre_norm\\.(\\w+)", "voxel_encoder.pre_norm.$1"));
  point_layer("encoder_mlp\\.(\\d+)\\.", "voxel_encoder.ffe_layers.$1.");
  // The last encoder layer is a bare Linear in FRNet (ffe_layers.3.weight, .bias).
  r.insert(r.end() - 2, rule(B + "encoder_mlp\\.3\\.linear\\.(weight|bias)", "voxel_encoder.ffe_layers.3.$1"));
  r.push_back(rule(B + "compression\\.linear\\.(weight|bias)", "voxel_encoder.compression_layers.0.$1"));
  for (int i = 0; i < 3; ++i)
    conv_bn("stem\\." + std::to_string(i) + "\\.", "backbone.stem." + std::to_string(3 * i) + ".",
            "backbone.stem." + std::to_string(3 * i + 1) + ".");
  point_layer("point_stem\\.", "backbone.point_stem.");
  conv_bn("fusion_stem\\.", "backbone.fusion_stem.0.", "backbone.fusion_stem.1.");
  for (int s = 0; s < 4; ++s) {
    const std::string ss = std::to_string(s), layer = "backbone.layer" + std::to_string(s + 1) + ".";
    conv_bn("stages\\." + ss + "\\.(\\d+)\\.conv1\\.", layer + "$1.conv1.", layer + "$1.bn1.");
    conv_bn("stages\\." + ss + "\\.(\\d+)\\.conv2\\.", layer + "$1.conv2.", layer + "$1.bn2.");
    conv_bn("stages\\." + ss + "\\.(\\d+)\\.downsample\\.", layer + "$1.downsample.0.", layer + "$1.downsample.1.");
  }
  point_layer("point_fusion\\.(\\d+)\\.", "backbone.point_fusion_layers.$1.");
  conv_bn("pixel_fusion\\.(\\d+)\\.", "backbone.pixel_fusion_layers.$1.0.", "backbone.pixel_fusion_layers.$1.1.");
  conv_bn("attention\\.(\\d+)\\.0\\.", "backbone.attention_layers.$1.0.", "backbone.attention_layers.$1.1.");
  conv_bn("attention\\.(\\d+)\\.1\\.", "backbone.attention_layers.$1.3.", "backbone.attention_layers.$1.4.");
  conv_bn("fuse_layers\\.0\\.", "backbone.fuse_layer1.conv.", "backbone.fuse_layer1.bn.");
  conv_bn("fuse_layers\\.1\\.", "backbone.fuse_layer2.conv.", "backbone.fuse_layer2.bn.");
  point_layer("point_fuse_layers\\.0\\.", "backbone.point_fuse_layer1.");
  point_layer("point_fuse_layers\\.1\\.", "backbone.point_fuse_layer2.");
  // FRHead: 4 point layers then the classifier (index 4 in our list).
  r.push_back(rule(B + "decode_head\\.4\\.(weight|bias)", "decode_head.conv_seg.$1"));
  point_layer("decode_head\\.(\\d+)\\.", "decode_head.mlps.$1.");
  r.push_back(rule(B + "frustum_heads\\.(\\d+)\\.(weight|bias)", "auxiliary_head.$1.conv_seg.$2"));
  number_groups(r);
  return r;
}

// LiMoE / SuperFlow stage 1: backbone_3d.conv0 (stem), conv1-4 (k2s2 downs), block1-4 (encoder
// blocks), conv5-8 (transposed ups), block5-8 (decoder blocks); head_3d.conv_seg = the 64-D projection.
std::vector<KeyRule> limoe_stage1_rules() {
  std::vector<KeyRule> r;
  auto conv_module = [&](const std::string& ours, const std::string& up) {
    add_conv_module(r, ours, up, kLimoeConvModule);
  };
  auto block = [&](const std::string& ours, const std::string& up) { add_basic_block(r, ours, up, kLimoeBlock); };
  conv_module("backbone\\.stem\\.(\\d+)\\.", "backbone_3d.conv0.$1.");
  for (int l = 0; l < 4; ++l) {
    const std::string ls = std::to_string(l);
    conv_module("backbone\\.encoder\\." + ls + "\\.0\\.", "backbone_3d.conv" + std::to_string(l + 1) + ".");
    // Our encoder level l holds the k2s2 module at index 0 and block j at index j + 1.
    for (int j = 0; j < 8; ++j)
      block("backbone\\.encoder\\." + ls + "\\." + std::to_string(j + 1) + "\\.",
            "backbone_3d.block" + std::to_string(l + 1) + "." + std::to_string(j) + ".");
    conv_module("backbone\\.decoder\\." + ls + "\\.up\\.", "backbone_3d.conv" + std::to_string(l + 5) + ".");
    block("backbone\\.decoder\\." + ls + "\\.blocks\\.(\\d+)\\.", "backbone_3d.block" + std::to_string(l + 5) + ".$1.");
  }
  r.push_back(rule("backbone\\.point_transforms\\.(\\d+)\\.(\\d+)\\.(\\w+)", "backbone_3d.point_transforms.$1.$2.$3"));
  r.push_back(rule("head_3d\\.proj\\.(weight|bias)", "head_3d.conv_seg.$1"));
  number_groups(r);
  return r;
}

// An mmdet3d MinkUNet-family segmentor (19 SemanticKITTI / 16 nuScenes classes) for our net `net`.
UpstreamFormat mmdet3d_unet_format(const std::string& net, const std::string& description) {
  UpstreamFormat m;
  m.name = "mmdet3d-" + net;
  m.net_types = {net};
  m.description = description;
  m.variants = {{"semantickitti", 19, "mmdet3d-" + net + "_semantickitti.json", "semantickitti", ""},
                {"nuscenes", 16, "mmdet3d-" + net + "_nuscenes.json", "nuscenes", ""}};
  m.head_key = "decode_head.conv_seg.weight";
  m.rules = mmdet3d_unet_rules();
  return m;
}

std::vector<UpstreamFormat> build_formats() {
  std::vector<UpstreamFormat> f;
  f.push_back(mmdet3d_unet_format("minkunet34",
                                   "mmdetection3d v1.x MinkUNet-34 w32, torchsparse backend (MinkUNetBackbone + "
                                   "MinkUNetHead)"));
  f.push_back(mmdet3d_unet_format("spvcnn34",
                                   "mmdetection3d v1.x SPVCNN w32 (SPVCNNBackbone: MinkUNet-34 + point transforms, "
                                   "MinkUNetHead)"));
  {
    UpstreamFormat m;
    m.name = "frnet";
    m.net_types = {"frnet"};
    m.description = "official FRNet (Xiangxu-0103/FRNet): frustum encoder, FRNet backbone, FRHead, frustum heads";
    m.variants = {{"semantickitti", 20, "frnet_semantickitti.json", "semantickitti", ""},
                  {"nuscenes", 17, "frnet_nuscenes.json", "nuscenes", ""}};
    m.head_key = "decode_head.conv_seg.weight";
    m.rules = frnet_rules();
    m.upstream_order = {"backbone.stem.", "backbone.point_stem.", "backbone.fusion_stem.",
                        "backbone.point_fusion_layers.", "backbone.pixel_fusion_layers.", "backbone.attention_layers.",
                        "backbone.layer1.", "backbone.layer2.", "backbone.layer3.", "backbone.layer4.",
                        "backbone.fuse_layer1.", "backbone.point_fuse_layer1.", "backbone.fuse_layer2.",
                        "backbone.point_fuse_layer2.", "decode_head.conv_seg.", "decode_head.mlps.", "auxiliary_head.",
                        "voxel_encoder."};
    f.push_back(std::move(m));
  }
  {
    UpstreamFormat m;
    m.name = "limoe-slidr";
    m.net_types = {"minkunet34", "spvcnn34"};
    m.description = "official LiMoE / SuperFlow stage-1 MinkUNet-34 or SPVCNN (backbone_3d + head_3d; for init_from)";
    m.backbone_only = true;
    m.variants = {{"nuscenes", 0, "limoe-stage1-spvcnn34_nuscenes.json", "nuscenes",
                   "backbone_3d.point_transforms.0.0.weight"},
                  {"nuscenes", 0, "limoe-stage1-minkunet34_nuscenes.json", "nuscenes", ""}};
    m.probe_key = "backbone_3d.conv0.0.conv.kernel";
    m.rules = limoe_stage1_rules();
    m.ignored_upstream = {std::regex("backbone_2d\\..*"), std::regex("head_2d\\..*")};
    m.accepted_prefixes = {"model.", "state_dict."};
    f.push_back(std::move(m));
  }
  return f;
}

}  // namespace

const std::vector<UpstreamFormat>& upstream_formats() {
  static const std::vector<UpstreamFormat> formats = build_formats();
  return formats;
}

std::string format_names() {
  std::string s;
  for (const auto& f : upstream_formats()) s += (s.empty() ? "" : ", ") + f.name;
  return s;
}

const UpstreamFormat& find_format(const std::string& name) {
  for (const auto& f : upstream_formats())
    if (f.name == name) return f;
  throw std::invalid_argument("unknown format \"" + name + "\" (known: " + format_names() + ")");
}

}  // namespace limoe::stages::convert

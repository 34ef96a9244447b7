// convert's building blocks against hand-worked values: the 3x3x3 offset permutation between our
// z-fastest order and torchsparse's x-fastest order, kernel layouts, the naming tables (every key
// of every registered format's net has exactly one upstream name, and no two share one), and the
// import errors a wrong file gets. The numeric equality with upstream's nets is proven against the
// independent PyTorch reference in tests/python/test_interop.py.
#include <torch/torch.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "backbones/registry.h"
#include "limoe/config/config.h"
#include "limoe/io/pth/pth_file.h"
#include "stages/common/heads.h"
#include "stages/convert/convert.h"
#include "stages/convert/key_rules.h"
#include "stages/convert/upstream_format.h"
#include "stages/engine/checkpoint.h"
#include "stages/probe/segmentation_task.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
namespace fs = std::filesystem;
namespace conv = limoe::stages::convert;

// Our offset index of (dx, dy, dz) in {-1, 0, 1}^3 (ops/README.md) and torchsparse's.
int64_t ours_index(int dx, int dy, int dz) { return ((dx + 1) * 3 + (dy + 1)) * 3 + (dz + 1); }
int64_t torchsparse_index(int dx, int dy, int dz) { return (dz + 1) * 9 + (dy + 1) * 3 + (dx + 1); }

nlohmann::json model_config(const std::string& file) {
  return limoe::config::resolve_config(limoe::test::source_path("configs/_base_/models/upstream/" + file).string(), {});
}

}  // namespace

TEST_CASE("convert: 3x3x3 offsets map between z-fastest and x-fastest order", "[convert]") {
  const auto perm = conv::swap_xz_offsets_3x3x3();
  REQUIRE(perm.size() == 27);
  CHECK(perm[ours_index(1, 0, -1)] == 5);   // worked by hand: ours 21 <-> torchsparse (0*3+1)*3+2 = 5
  CHECK(ours_index(1, 0, -1) == 21);
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) CHECK(perm[ours_index(dx, dy, dz)] == torchsparse_index(dx, dy, dz));
  // A kernel whose slice k holds the value k: ours[o] must be upstream[perm[o]].
  const at::Tensor up = at::arange(27, at::kFloat).view({27, 1, 1}).expand({27, 2, 3}).contiguous();
  const at::Tensor ours = conv::to_ours(up, conv::Layout::kTorchsparseKernel, {27, 2, 3}, "k");
  CHECK(ours[ours_index(-1, -1, 1)][0][0].item<float>() == static_cast<float>(torchsparse_index(-1, -1, 1)));
  CHECK(at::equal(conv::to_upstream(ours, conv::Layout::kTorchsparseKernel, "k"), up));
}

TEST_CASE("convert: K = 2 keeps its order, K = 1 drops the offset axis, shapes are checked", "[convert]") {
  const at::Tensor k2 = at::randn({8, 3, 5});
  CHECK(at::equal(conv::to_ours(k2, conv::Layout::kTorchsparseKernel, {8, 3, 5}, "k2"), k2));
  const at::Tensor k1 = at::randn({3, 5});
  const at::Tensor ours = conv::to_ours(k1, conv::Layout::kTorchsparseKernel, {1, 3, 5}, "k1");
  CHECK(ours.sizes() == at::IntArrayRef({1, 3, 5}));
  CHECK(at::equal(conv::to_upstream(ours, conv::Layout::kTorchsparseKernel, "k1"), k1));
  CHECK_THROWS_WITH(conv::to_ours(at::randn({27, 4, 32}), conv::Layout::kTorchsparseKernel, {27, 4, 64}, "net.0.kernel"),
                    Catch::Contains("net.0.kernel") && Catch::Contains("[27, 4, 32]") && Catch::Contains("[27, 4, 64]"));
}

TEST_CASE("convert: every key of every format's net has one upstream name", "[convert]") {
  for (const auto& f : conv::upstream_formats()) {
    for (const auto& v : f.variants) {
      INFO(f.name << " " << v.model_config);
      nlohmann::json cfg = model_config(v.model_config);
      std::shared_ptr<torch::nn::Module> model;
      if (f.backbone_only) {
        auto m = std::make_shared<torch::nn::Module>();
        auto b = limoe::backbones::build_backbone(cfg["model"]["backbone"], "model.backbone");
        m->register_module("backbone", b);
        m->register_module("head_3d", limoe::stages::Head3d(b->feature_dim(), 64));
        model = m;
      } else {
        model = std::make_shared<limoe::stages::SegmentationModelImpl>(cfg["model"]["backbone"], v.head_rows,
                                                                       limoe::stages::SegmentationHead::kBackbone);
      }
      std::set<std::string> names;
      for (const auto& [k, t] : limoe::stages::module_state(*model)) {
        const conv::MappedKey m = conv::map_key(f.rules, k);
        INFO(k);
        REQUIRE(!m.upstream.empty());
        CHECK(names.insert(m.upstream).second);
      }
    }
  }
}

TEST_CASE("convert: mmdet3d names of a few keys, worked out from mmdetection3d's modules", "[convert]") {
  struct Row {
    const char* format;
    const char* ours;
    const char* upstream;
  };
  const Row rows[] = {
      {"mmdet3d-minkunet34", "backbone.stem.1.norm.bn.running_var", "backbone.conv_input.1.net.1.running_var"},
      {"mmdet3d-minkunet34", "backbone.encoder.2.0.conv.weight", "backbone.encoder.2.0.net.0.kernel"},
      {"mmdet3d-minkunet34", "backbone.encoder.2.1.down_bn.bn.weight", "backbone.encoder.2.1.downsample.1.weight"},
      {"mmdet3d-minkunet34", "backbone.decoder.3.blocks.1.conv2.weight", "backbone.decoder.3.1.1.net.3.kernel"},
      {"mmdet3d-minkunet34", "backbone.decoder.0.up.norm.bn.bias", "backbone.decoder.0.0.net.1.bias"},
      {"mmdet3d-minkunet34", "backbone.head.weight", "decode_head.conv_seg.weight"},
      {"frnet", "backbone.stem.2.bn.weight", "backbone.stem.7.weight"},
      {"frnet", "backbone.stages.3.0.downsample.conv.weight", "backbone.layer4.0.downsample.0.weight"},
      {"frnet", "backbone.attention.1.1.bn.running_mean", "backbone.attention_layers.1.4.running_mean"},
      {"frnet", "backbone.encoder_mlp.3.linear.bias", "voxel_encoder.ffe_layers.3.bias"},
      {"frnet", "backbone.encoder_mlp.1.bn.weight", "voxel_encoder.ffe_layers.1.1.weight"},
      {"frnet", "backbone.decode_head.4.weight", "decode_head.conv_seg.weight"},
      {"frnet", "backbone.frustum_heads.2.bias", "auxiliary_head.2.conv_seg.bias"},
      {"limoe-slidr", "backbone.encoder.1.3.bn2.bn.weight", "backbone_3d.block2.2.norm2.weight"},
      {"limoe-slidr", "backbone.decoder.2.up.conv.weight", "backbone_3d.conv7.conv.kernel"},
      {"limoe-slidr", "head_3d.proj.weight", "head_3d.conv_seg.weight"},
  };
  for (const Row& r : rows) {
    INFO(r.format << ": " << r.ours);
    CHECK(conv::map_key(conv::find_format(r.format).rules, r.ours).upstream == r.upstream);
  }
  CHECK_THROWS_WITH(conv::find_format("mmdet3d-pointnet"), Catch::Contains("mmdet3d-minkunet34"));
}

TEST_CASE("convert: wrong or broken files give one error naming the file and the key", "[convert]") {
  const fs::path dir = limoe::test::scratch_dir("convert_errors");
  // A state dict of another net: one tensor with a head of 19 rows but nothing else.
  limoe::io::pth::StateDict sd{{"decode_head.conv_seg.weight", at::zeros({19, 96})},
                               {"decode_head.conv_seg.bias", at::zeros({19})}};
  const std::string other = (dir / "other.pth").string();
  limoe::io::pth::write_pth(other, sd);
  conv::ConvertOptions o;
  o.format = "mmdet3d-minkunet34";
  o.input = other;
  o.output = (dir / "out.ckpt").string();
  CHECK_THROWS_WITH(conv::import_checkpoint(o), Catch::Contains(other) && Catch::Contains("backbone.conv_input.0.net.0.kernel"));
  CHECK(!fs::exists(o.output));
  // A head of an unknown size.
  limoe::io::pth::write_pth(other, {{"decode_head.conv_seg.weight", at::zeros({7, 96})}});
  CHECK_THROWS_WITH(conv::import_checkpoint(o), Catch::Contains("7 rows"));
  // A truncated zip.
  const std::string cut = (dir / "cut.pth").string();
  {
    const std::string bytes = limoe::io::pth::pth_bytes(limoe::io::pth::state_dict_value(sd));
    std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  o.input = cut;
  CHECK_THROWS_WITH(conv::import_checkpoint(o), Catch::Contains(cut));
  CHECK(!fs::exists(o.output));
  // The output may not be the input, nor an existing file without --force.
  o.output = cut;
  CHECK_THROWS_WITH(conv::import_checkpoint(o), Catch::Contains("is the input file"));
  fs::remove_all(dir);
}

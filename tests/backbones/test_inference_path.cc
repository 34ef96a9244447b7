// The in-place inference path of the nets (eval mode with autograd off: BN, activations and
// residual adds overwrite the layers' own fresh outputs) against the out-of-place path the same
// nets take in eval mode with autograd on.
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <string>
#include <vector>

#include "backbones/registry.h"
#include "tests/backbones/test_scene.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;

namespace {

std::vector<at::Tensor> outputs(const bb::BackboneOutput& o) {
  std::vector<at::Tensor> v;
  for (const auto& t : {o.point_feats, o.logits, o.voxel_feats, o.voxel_logits})
    if (t.defined()) v.push_back(t.detach());
  for (const auto& t : o.range_feats) v.push_back(t.detach());
  for (const auto& t : o.range_logits) v.push_back(t.detach());
  return v;
}

void check_inference_path(const std::string& net_name) {
  torch::manual_seed(3);
  auto net = bb::build_backbone(limoe::test::tiny_backbone_config(net_name));
  {
    // Fresh BatchNorms are identities (mean 0, var 1, weight 1, bias 0); give every statistic
    // and affine parameter a value so a wrong alpha or beta changes the output.
    torch::NoGradGuard ng;
    for (auto& b : net->named_buffers()) {
      if (b.key().find("running_mean") != std::string::npos) b.value().normal_(0, 0.5);
      if (b.key().find("running_var") != std::string::npos) b.value().uniform_(0.5, 2.0);
    }
    for (auto& p : net->named_parameters()) {
      const std::string& k = p.key();
      if (k.find("bn.weight") != std::string::npos || k.find("bn1.weight") != std::string::npos ||
          k.find("bn2.weight") != std::string::npos)
        p.value().uniform_(0.5, 1.5);
      if (k.find("bn.bias") != std::string::npos || k.find("bn1.bias") != std::string::npos ||
          k.find("bn2.bias") != std::string::npos)
        p.value().normal_(0, 0.3);
    }
  }
  net->eval();
  std::vector<limoe::test::TestScan> scans{limoe::test::make_scan(limoe::test::kBeams, 120, limoe::test::kUp,
                                                                  limoe::test::kDown, 5),
                                           limoe::test::make_scan(limoe::test::kBeams, 120, limoe::test::kUp,
                                                                  limoe::test::kDown, 6)};
  bb::BackboneInput in = limoe::test::make_input(scans);
  const at::Tensor points_before = in.points.clone();
  std::vector<at::Tensor> ref = outputs(net->forward(in));  // autograd on: out-of-place path
  std::vector<at::Tensor> got;
  {
    torch::NoGradGuard ng;
    got = outputs(net->forward(in));
  }
  CHECK(at::equal(in.points, points_before));  // the input is never overwritten
  REQUIRE(got.size() == ref.size());
  REQUIRE(!ref.empty());
  for (size_t i = 0; i < ref.size(); ++i) {
    REQUIRE(got[i].sizes() == ref[i].sizes());
    const double scale = 1.0 + ref[i].abs().max().item<double>();
    INFO(net_name << " output " << i);
    CHECK((got[i] - ref[i]).abs().max().item<double>() <= 1e-5 * scale);
    CHECK(ref[i].std().item<double>() > 0);  // not a degenerate output
  }
}

}  // namespace

TEST_CASE("MinkUNet: in-place inference path equals the out-of-place eval path", "[backbones][minkunet][inference]") {
  check_inference_path("minkunet34");
}
TEST_CASE("SPVCNN: in-place inference path equals the out-of-place eval path", "[backbones][spvcnn][inference]") {
  check_inference_path("spvcnn34");
}
TEST_CASE("FRNet: in-place inference path equals the out-of-place eval path", "[backbones][frnet][inference]") {
  check_inference_path("frnet");
}

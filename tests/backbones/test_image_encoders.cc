// Image encoders: a TorchScript file made by python3-torch at test time (outputs compared with
// Python's own), and the built-in small CNN.
#include <nlohmann/json.hpp>
#include <torch/script.h>
#include <torch/torch.h>

#include <cstdlib>
#include <fstream>

#include "backbones/image_encoder.h"
#include "backbones/image_encoder_torchscript.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;

namespace {

// Writes enc.pt (a conv encoder, stride 4, 16 channels), bad.pt (returns rank 3) and ref.pt (the
// input and Python's output as buffers) into `dir`.
const char* kExport = R"PY(
import sys, torch
out = sys.argv[1]
class Enc(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.c1 = torch.nn.Conv2d(3, 8, 3, stride=2, padding=1)
        self.bn = torch.nn.BatchNorm2d(8)
        self.c2 = torch.nn.Conv2d(8, 16, 3, stride=2, padding=1)
    def forward(self, x):
        return self.c2(torch.relu(self.bn(self.c1(x))))
class Bad(torch.nn.Module):
    def forward(self, x):
        return x.mean(1)
class Ref(torch.nn.Module):
    def __init__(self, x, y):
        super().__init__()
        self.register_buffer("x", x)
        self.register_buffer("y", y)
    def forward(self):
        return self.y
torch.manual_seed(0)
m = Enc().eval()
with torch.no_grad():
    m.bn.running_mean.uniform_(-0.5, 0.5)
    m.bn.running_var.uniform_(0.5, 1.5)
x = torch.linspace(-2, 2, 2 * 3 * 36 * 52).reshape(2, 3, 36, 52)
with torch.no_grad():
    y = m(x)
torch.jit.script(m).save(out + "/enc.pt")
torch.jit.script(Bad()).save(out + "/bad.pt")
torch.jit.script(Ref(x, y)).save(out + "/ref.pt")
)PY";

std::filesystem::path export_models() {
  static std::filesystem::path dir;
  if (!dir.empty()) return dir;
  dir = limoe::test::scratch_dir("torchscript_encoder");
  {
    std::ofstream f(dir / "export.py");
    f << kExport;
  }
  const std::string cmd = "/usr/bin/python3 " + (dir / "export.py").string() + " " + dir.string();
  REQUIRE(std::system(cmd.c_str()) == 0);
  return dir;
}

}  // namespace

TEST_CASE("TorchScript image encoder reproduces Python's output, frozen", "[backbones][image]") {
  auto dir = export_models();
  nlohmann::json cfg = {{"type", "torchscript"}, {"path", (dir / "enc.pt").string()}};
  auto enc = bb::build_image_encoder(cfg);
  CHECK(enc->feature_dim() == 16);  // found by the probe forward
  auto ref = torch::jit::load((dir / "ref.pt").string());
  at::Tensor x = ref.attr("x").toTensor(), y = ref.attr("y").toTensor();
  at::Tensor got = enc->forward(x);
  REQUIRE(got.sizes() == torch::IntArrayRef({2, 16, 9, 13}));
  CHECK(torch::allclose(got, y, 1e-5, 1e-5));
  CHECK(!got.requires_grad());  // a frozen teacher: no autograd graph
  // Given feature_dim is checked against the output.
  cfg["feature_dim"] = 32;
  CHECK_THROWS_WITH(bb::build_image_encoder(cfg)->forward(x), Catch::Contains("expected feature_dim 32"));
}

TEST_CASE("TorchScript image encoder errors name the file", "[backbones][image]") {
  auto dir = export_models();
  nlohmann::json missing = {{"type", "torchscript"}, {"path", (dir / "nope.pt").string()}};
  CHECK_THROWS_WITH(bb::build_image_encoder(missing), Catch::Contains("nope.pt: no such file"));
  {
    std::ofstream junk(dir / "junk.pt");
    junk << "not a zip";
  }
  nlohmann::json junk = {{"type", "torchscript"}, {"path", (dir / "junk.pt").string()}};
  CHECK_THROWS_WITH(bb::build_image_encoder(junk), Catch::Contains("junk.pt: not a loadable TorchScript"));
  nlohmann::json bad = {{"type", "torchscript"}, {"path", (dir / "bad.pt").string()}};
  CHECK_THROWS_WITH(bb::build_image_encoder(bad), Catch::Contains("bad.pt") && Catch::Contains("[B, C, h, w]"));
  nlohmann::json typo = {{"type", "torchscript"}, {"path", "x"}, {"feature_dims", 3}};
  CHECK_THROWS_WITH(bb::build_image_encoder(typo), Catch::Contains("model.image_encoder.feature_dims: unknown key"));
  auto enc = bb::build_image_encoder({{"type", "torchscript"}, {"path", (dir / "enc.pt").string()}});
  CHECK_THROWS_WITH(enc->forward(torch::zeros({2, 4, 8, 8})), Catch::Contains("[B, 3, H, W]"));
}

TEST_CASE("small CNN encoder: stride 4, 64-D, trainable, save/load", "[backbones][image]") {
  torch::manual_seed(0);
  auto enc = bb::build_image_encoder({{"type", "small_cnn"}});
  CHECK(enc->feature_dim() == 64);
  at::Tensor x = torch::randn({2, 3, 64, 96});
  at::Tensor y = enc->forward(x);
  CHECK(y.sizes() == torch::IntArrayRef({2, 64, 16, 24}));
  CHECK(enc->forward(torch::randn({1, 3, 30, 42})).sizes() == torch::IntArrayRef({1, 64, 8, 11}));
  (y * torch::randn_like(y)).sum().backward();
  for (const auto& p : enc->named_parameters()) {
    INFO(p.key());
    REQUIRE(p.value().grad().defined());
    CHECK(torch::isfinite(p.value().grad()).all().item<bool>());
  }
  enc->eval();
  torch::NoGradGuard ng;
  at::Tensor ref = enc->forward(x);
  auto path = limoe::test::scratch_dir("small_cnn") / "enc.pt";
  torch::save(std::static_pointer_cast<torch::nn::Module>(enc), path.string());
  auto other = bb::build_image_encoder({{"type", "small_cnn"}});
  auto m = std::static_pointer_cast<torch::nn::Module>(other);
  torch::load(m, path.string());
  other->eval();
  CHECK(torch::equal(other->forward(x), ref));
  CHECK_THROWS_WITH(bb::build_image_encoder({{"type", "vit"}}), Catch::Contains("unknown image encoder \"vit\""));
}

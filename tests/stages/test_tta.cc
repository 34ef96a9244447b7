// Test-time augmentation: the documented views by hand; N = 1 is bit-identical to no TTA; N > 1
// equals a slow reference that flips / rotates the scan here, runs the model per copy and sums
// softmaxes; models invariant or odd under the flips by construction; SMS-style several outputs;
// bad N names the option.
#include <torch/script.h>
#include <torch/torch.h>

#include <cmath>
#include <functional>
#include <vector>

#include <nlohmann/json.hpp>

#include "stages/eval/evaluate.h"
#include "stages/eval/segmentor.h"
#include "stages/eval/tta.h"
#include "stages/export/export_model.h"
#include "stages/export/export_tta.h"
#include "tests/stages/eval_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::tta_views;

// The evaluation tests' trained probe (voxelisation makes it far from flip-invariant).
const limoe::stages::LoadedSegmentor& tta_probe_model() { return limoe::test::tiny_probe_on_mixture(); }

limoe::data::Scan tta_test_scan(int64_t n, uint64_t seed) {
  torch::manual_seed(seed);
  limoe::data::Scan s;
  s.points = torch::cat({torch::rand({n, 3}) * 40 - 20, torch::rand({n, 1})}, 1);
  s.points.select(1, 2).mul_(0.1);
  s.source = "tta_test_scan";
  return s;
}

// The views written out by hand (docs/evaluation.md): (x, y) -> image, per view, in tta_views order.
using TtaXY = std::function<std::pair<float, float>(float, float)>;
std::vector<TtaXY> hand_views(int64_t n) {
  const TtaXY id = [](float x, float y) { return std::make_pair(x, y); };
  const TtaXY fy = [](float x, float y) { return std::make_pair(x, -y); };
  const TtaXY r180 = [](float x, float y) { return std::make_pair(-x, -y); };
  const TtaXY fy_r180 = [](float x, float y) { return std::make_pair(-x, y); };  // = the x flip
  const TtaXY r90 = [](float x, float y) { return std::make_pair(-y, x); };
  const TtaXY fy_r90 = [](float x, float y) { return std::make_pair(y, x); };
  const TtaXY r270 = [](float x, float y) { return std::make_pair(y, -x); };
  const TtaXY fy_r270 = [](float x, float y) { return std::make_pair(-y, -x); };
  if (n == 2) return {id, fy};
  if (n == 4) return {id, fy, r180, fy_r180};
  return {id, fy, r90, fy_r90, r180, fy_r180, r270, fy_r270};
}

// Slow reference: copy the scan point by point through the hand view, run the model, sum softmaxes.
at::Tensor reference_vote(const std::function<at::Tensor(const limoe::backbones::BackboneInput&)>& logits,
                          const limoe::data::Scan& scan, int64_t n) {
  at::Tensor sum;
  for (const TtaXY& v : hand_views(n)) {
    limoe::data::Scan copy = scan;
    copy.points = scan.points.clone();
    auto a = copy.points.accessor<float, 2>();
    for (int64_t i = 0; i < copy.points.size(0); ++i) {
      const auto [x, y] = v(a[i][0], a[i][1]);
      a[i][0] = x;
      a[i][1] = y;
    }
    const at::Tensor p = logits(limoe::backbones::BackboneInput::from_batch(limoe::data::collate({copy}))).softmax(1);
    sum = sum.defined() ? sum + p : p;
  }
  return sum;
}

limoe::stages::LoadedSegmentor tta_fake_model(std::function<at::Tensor(const at::Tensor& points)> f, int64_t classes) {
  limoe::stages::LoadedSegmentor m;
  m.path = "fake.ckpt";
  m.num_classes = classes;
  m.logits = [f](const limoe::backbones::BackboneInput& in) { return f(in.points); };
  return m;
}

}  // namespace

TEST_CASE("tta_views: the documented sets, exact quarter turns; bad N names --tta", "[stages][eval][tta]") {
  CHECK(tta_views(1).size() == 1);
  for (int64_t n : {2, 4, 8}) {
    INFO("N = " << n);
    const auto views = tta_views(n);
    const auto hand = hand_views(n);
    REQUIRE(views.size() == hand.size());
    const at::Tensor p = torch::tensor({{1.5f, -2.25f, 0.5f, 0.25f}, {-3.0f, 0.75f, -1.0f, 1.0f}});
    for (size_t k = 0; k < views.size(); ++k) {
      INFO(views[k].name());
      const at::Tensor q = limoe::stages::apply_tta_view(p, views[k]);
      for (int64_t i = 0; i < 2; ++i) {
        const auto [x, y] = hand[k](p[i][0].item<float>(), p[i][1].item<float>());
        CHECK(q[i][0].item<float>() == x);  // exact, not approximate
        CHECK(q[i][1].item<float>() == y);
        CHECK(q[i][2].item<float>() == p[i][2].item<float>());
        CHECK(q[i][3].item<float>() == p[i][3].item<float>());
      }
    }
  }
  // 6 views: rotations by 0, 120, 240 degrees, each unflipped and flipped.
  const auto six = tta_views(6);
  REQUIRE(six.size() == 6);
  const at::Tensor q = limoe::stages::apply_tta_view(torch::tensor({{1.0f, 0.0f, 0.0f, 0.0f}}), six[2]);
  CHECK(q[0][0].item<float>() == Approx(std::cos(2 * M_PI / 3)));
  CHECK(q[0][1].item<float>() == Approx(std::sin(2 * M_PI / 3)));
  for (int64_t bad : {0, -2, 3, 7, 34}) {
    INFO(bad);
    CHECK_THROWS_WITH(tta_views(bad), Catch::Contains("--tta " + std::to_string(bad)) && Catch::Contains("even"));
  }
}

TEST_CASE("TTA on a trained probe: N = 1 is no TTA bit for bit; N = 2, 4, 8 equal the slow reference",
          "[stages][eval][tta]") {
  const auto& model = tta_probe_model();
  const limoe::data::Scan scan = tta_test_scan(400, 5);
  const at::Tensor plain = model.logits(limoe::backbones::BackboneInput::from_batch(limoe::data::collate({scan})));
  CHECK(limoe::stages::tta_logits(model, scan, 1).equal(plain));
  for (int64_t n : {2, 4, 8}) {
    INFO("N = " << n);
    const at::Tensor votes = limoe::stages::tta_logits(model, scan, n);
    const at::Tensor ref = reference_vote(model.logits, scan, n);
    REQUIRE(votes.sizes() == plain.sizes());
    CHECK(torch::allclose(votes, ref, 1e-5, 1e-6));
    CHECK(torch::allclose(votes.sum(1), torch::full({scan.num_points()}, static_cast<float>(n)), 1e-4, 1e-4));
  }
  // The voxel net is not flip-invariant, so the votes are not just N x its own softmax.
  CHECK_FALSE(torch::allclose(limoe::stages::tta_logits(model, scan, 4), 4 * plain.softmax(1), 1e-3, 1e-3));
}

TEST_CASE("TTA on models invariant / odd under the flips by construction; several outputs (SMS)", "[stages][eval][tta]") {
  const limoe::data::Scan scan = tta_test_scan(64, 9);
  // Depends on the radius, z and intensity only: every view sees the same logits.
  const auto radial = tta_fake_model(
      [](const at::Tensor& p) {
        const at::Tensor r = (p.select(1, 0).square() + p.select(1, 1).square()).sqrt();
        return torch::stack({r * 0.1, p.select(1, 2), p.select(1, 3)}, 1);
      },
      3);
  const at::Tensor plain = radial.logits(limoe::backbones::BackboneInput::from_batch(limoe::data::collate({scan})));
  for (int64_t n : {2, 4, 8, 16}) {
    INFO("N = " << n);
    const at::Tensor v = limoe::stages::tta_logits(radial, scan, n);
    CHECK(torch::allclose(v, static_cast<double>(n) * plain.softmax(1), 1e-5, 1e-6));
    CHECK(v.argmax(1).equal(plain.argmax(1)));
  }
  // Odd in y: the y flip swaps the two classes, so the vote over {identity, y flip} is 1 : 1.
  const auto handed = tta_fake_model([](const at::Tensor& p) { return torch::stack({p.select(1, 1), -p.select(1, 1)}, 1); }, 2);
  const at::Tensor two = limoe::stages::tta_logits(handed, scan, 2);
  CHECK(torch::allclose(two, torch::ones_like(two), 1e-5, 1e-6));
  // Several outputs (the SMS path: per-net and fused logits) are voted one by one.
  const std::function<std::vector<at::Tensor>(const limoe::backbones::BackboneInput&)> both =
      [&](const limoe::backbones::BackboneInput& in) {
        return std::vector<at::Tensor>{radial.logits(in), handed.logits(in)};
      };
  const auto votes = limoe::stages::tta_vote(both, scan, 4);
  REQUIRE(votes.size() == 2);
  CHECK(torch::allclose(votes[0], 4 * plain.softmax(1), 1e-5, 1e-6));
  CHECK(torch::allclose(votes[1], reference_vote(handed.logits, scan, 4), 1e-5, 1e-6));
}

TEST_CASE("evaluate_segmentor --tta: N = 1 equals no TTA; N = 4 counts the reference votes' argmax", "[stages][eval][tta]") {
  const auto& model = tta_probe_model();
  limoe::stages::EvalData d;
  d.spec.root = limoe::test::mixture_dataset().string();
  d.spec.label_map = "synthetic";
  d.max_scans = 1;
  const auto plain = limoe::stages::evaluate_segmentor(model, d);
  d.tta = 4;
  const auto four = limoe::stages::evaluate_segmentor(model, d);
  const auto sel = limoe::stages::select_scans(d);
  limoe::data::Scan scan = sel.dataset->get(sel.rows[0]);
  scan.cameras.clear();
  limoe::metrics::ConfusionMatrix ref(model.num_classes);
  ref.update(reference_vote(model.logits, scan, 4).argmax(1), scan.labels);
  CHECK(four.confusion.counts() == ref.counts());
  CHECK(four.to_json()["tta"] == 4);
  CHECK(four.to_json()["tta_views"].size() == 4);
  CHECK(plain.to_json()["tta"] == 1);
  d.tta = 3;
  CHECK_THROWS_WITH(limoe::stages::evaluate_segmentor(model, d), Catch::Contains("--tta 3"));
}

TEST_CASE("export --tta 4: the baked-in TorchScript vote equals tta_logits of the checkpoint", "[stages][eval][tta][export]") {
  const auto& model = tta_probe_model();
  const fs::path out = limoe::test::scratch_dir("tta_export") / "probe_tta4.pt";
  limoe::stages::export_model(model.path, out.string());
  limoe::stages::bake_tta_into_export(out.string(), 4);
  torch::jit::Module m = torch::jit::load(out.string());
  const limoe::data::Scan scan = tta_test_scan(300, 11);
  torch::NoGradGuard no_grad;
  const at::Tensor got = m.forward({scan.points}).toTensor();
  const at::Tensor want = limoe::stages::tta_logits(model, scan, 4);
  REQUIRE(got.sizes() == want.sizes());
  CHECK(torch::allclose(got, want, 1e-4, 1e-5));
  const nlohmann::json meta = limoe::stages::export_metadata(m);
  CHECK(meta["tta"] == 4);
  CHECK(meta["tta_views"].size() == 4);
  CHECK(m.attr("num_classes").toInt() == model.num_classes);
  CHECK_THROWS_WITH(limoe::stages::wrap_with_tta(m, 3), Catch::Contains("--tta 3"));
}

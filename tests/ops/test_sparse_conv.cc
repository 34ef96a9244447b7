// limoe::sparse_conv3d / sparse_conv3d_mapped against dense conv3d / conv_transpose3d on a
// scattered grid (K = 1, 2, 3, 5; stride 1, 2; dilation; transposed; 2 scans; negative coords;
// float and double), gradients vs central differences, determinism, errors.
#include <ATen/ATen.h>

#include <tuple>

#include "ops/kernel_map.h"
#include "ops/sparse_conv.h"
#include "ops/voxelize.h"
#include "tests/ops/op_test_utils.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using limoe::ops::KernelMap;

constexpr int64_t kHalf = 8;  // coords in [-8, 8): dense index = coord + 8

at::Tensor random_coords(int64_t n, int64_t batches, int64_t lo = kHalf, int64_t hi = kHalf) {
  return limoe::test::random_voxel_coords(n, batches, lo, hi);
}

// Dense [B, C, E, E, E] grid holding feats at coords + shift.
at::Tensor densify(const at::Tensor& feats, const at::Tensor& coords, int64_t batches,
                   int64_t extent, int64_t shift) {
  at::Tensor dense = at::zeros({batches, feats.size(1), extent, extent, extent}, feats.options());
  auto c = coords.accessor<int32_t, 2>();
  for (int64_t r = 0; r < coords.size(0); ++r)
    dense.select(0, c[r][0])
        .select(1, c[r][1] + shift)
        .select(1, c[r][2] + shift)
        .select(1, c[r][3] + shift)
        .copy_(feats[r]);
  return dense;
}

at::Tensor read_dense(const at::Tensor& dense, const at::Tensor& coords, int64_t shift) {
  auto c = coords.accessor<int32_t, 2>();
  at::Tensor out = at::empty({coords.size(0), dense.size(1)}, dense.options());
  for (int64_t r = 0; r < coords.size(0); ++r)
    out[r].copy_(dense.select(0, c[r][0])
                     .select(1, c[r][1] + shift)
                     .select(1, c[r][2] + shift)
                     .select(1, c[r][3] + shift));
  return out;
}

// [K^3, Cin, Cout] -> conv3d weight [Cout, Cin, K, K, K] (conv_transpose3d: [Cin, Cout, ...]).
at::Tensor dense_weight(const at::Tensor& w, int64_t K, bool transposed) {
  at::Tensor v = w.view({K, K, K, w.size(1), w.size(2)});
  return transposed ? v.permute({3, 4, 0, 1, 2}).contiguous()
                    : v.permute({4, 3, 0, 1, 2}).contiguous();
}

// The dense reference of docs/architecture.md §5 read at out_coords.
at::Tensor dense_reference(const at::Tensor& feats, const at::Tensor& coords,
                           const at::Tensor& weight, int64_t K, int64_t s, int64_t d,
                           bool transposed, const at::Tensor& out_coords, int64_t batches) {
  const int64_t pad = K % 2 ? (K - 1) / 2 * d : 0;
  if (!transposed) {
    // Margin at the high end so even kernels (no padding) still produce every output.
    const int64_t extent = 2 * kHalf + d * (K - 1) + s;
    at::Tensor x = densify(feats, coords, batches, extent, kHalf);
    at::Tensor y = at::conv3d(x, dense_weight(weight, K, false), {}, s, pad, d);
    return read_dense(y, out_coords, kHalf / s);
  }
  // Coarse input grid large enough that the output covers every fine coordinate.
  const int64_t extent = 2 * kHalf / s + 2 + d * K;
  at::Tensor x = densify(feats, coords, batches, extent, kHalf / s);
  at::Tensor y = at::conv_transpose3d(x, dense_weight(weight, K, true), {}, s, pad, 0, 1, d);
  return read_dense(y, out_coords, kHalf);
}

// sparse_conv3d_mapped forward, then backward of `grad`, from fresh leaf copies of feats and
// weight: (output, feature gradient, weight gradient).
std::tuple<at::Tensor, at::Tensor, at::Tensor> conv_forward_backward(const at::Tensor& feats, const at::Tensor& weight,
                                                                     const at::Tensor& grad, const KernelMap& m) {
  at::Tensor f = feats.clone().requires_grad_(true);
  at::Tensor w = weight.clone().requires_grad_(true);
  at::Tensor out = limoe::ops::sparse_conv3d_mapped(f, w, m);
  out.backward(grad);
  return std::make_tuple(out.detach(), f.grad(), w.grad());
}

}  // namespace

TEST_CASE("sparse_conv3d equals dense conv3d / conv_transpose3d", "[ops][sparse_conv]") {
  const int64_t batches = 2;
  at::Tensor fine = random_coords(700, batches);
  struct Case {
    int64_t K, s, d;
  };
  const Case cases[] = {{1, 1, 1}, {2, 1, 1}, {3, 1, 1}, {5, 1, 1}, {1, 2, 1}, {2, 2, 1},
                        {3, 2, 1}, {5, 2, 1}, {3, 1, 2}, {2, 2, 2}, {3, 2, 2}};
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (const Case& cs : cases) {
      for (bool transposed : {false, true}) {
        for (auto [cin, cout] : {std::pair<int64_t, int64_t>{3, 4}, {5, 20}}) {
          DYNAMIC_SECTION(dtype << " K " << cs.K << " s " << cs.s << " d " << cs.d
                                << (transposed ? " transposed" : "") << " " << cin << "->"
                                << cout) {
            const int64_t k3 = cs.K * cs.K * cs.K;
            at::Tensor weight = at::randn({k3, cin, cout}, at::kDouble).to(dtype);
            at::Tensor in_coords = fine, out_given;
            if (transposed && cs.s > 1) {
              in_coords = limoe::ops::build_kernel_map(fine, 1, cs.s, 1, false, c10::nullopt)
                              .out_coords;
              out_given = fine;
            }
            at::Tensor feats = at::randn({in_coords.size(0), cin}, at::kDouble).to(dtype);
            auto [out, out_coords] = limoe::ops::sparse_conv3d(
                feats, in_coords, weight, cs.K, cs.s, cs.d, transposed,
                out_given.defined() ? c10::optional<at::Tensor>(out_given) : c10::nullopt);
            REQUIRE(out.scalar_type() == dtype);
            REQUIRE(out.size(0) == out_coords.size(0));
            REQUIRE(out.size(1) == cout);
            at::Tensor want = dense_reference(feats, in_coords, weight, cs.K, cs.s, cs.d,
                                              transposed, out_coords, batches);
            const double tol = dtype == at::kFloat ? 2e-4 : 1e-11;
            CHECK(at::allclose(out, want, tol, tol));
          }
        }
      }
    }
  }
}

TEST_CASE("sparse_conv3d_mapped equals sparse_conv3d and works from a reversed map",
          "[ops][sparse_conv]") {
  at::Tensor fine = random_coords(2000, 3, 20, 20);
  at::Tensor feats = at::randn({fine.size(0), 16});
  at::Tensor w3 = at::randn({27, 16, 24});
  KernelMap sub = limoe::ops::build_kernel_map(fine, 3, 1, 1, false, c10::nullopt);
  CHECK(limoe::test::bit_identical(limoe::ops::sparse_conv3d_mapped(feats, w3, sub),
                                   std::get<0>(limoe::ops::sparse_conv3d(
                                       feats, fine, w3, 3, 1, 1, false, c10::nullopt))));
  // int64 index lists are accepted and give the same result.
  CHECK(limoe::test::bit_identical(
      limoe::ops::sparse_conv3d_mapped(feats, w3, sub.in_index.to(at::kLong),
                                       sub.out_index.to(at::kLong), sub.offset_counts,
                                       sub.num_out()),
      limoe::ops::sparse_conv3d_mapped(feats, w3, sub)));
  // Pairs shuffled within each offset are re-sorted: same result, bit for bit.
  at::Tensor perm_in = sub.in_index.clone(), perm_out = sub.out_index.clone();
  int64_t start = 0;
  for (int64_t k = 0; k < 27; ++k) {
    const int64_t n = sub.offset_counts[k].item<int64_t>();
    at::Tensor perm = at::randperm(n) + start;
    perm_in.slice(0, start, start + n).copy_(sub.in_index.index_select(0, perm));
    perm_out.slice(0, start, start + n).copy_(sub.out_index.index_select(0, perm));
    start += n;
  }
  CHECK(limoe::test::bit_identical(
      limoe::ops::sparse_conv3d_mapped(feats, w3, perm_in, perm_out, sub.offset_counts,
                                       sub.num_out()),
      limoe::ops::sparse_conv3d_mapped(feats, w3, sub)));
  // Transposed conv from the reversed down map = from its own map.
  KernelMap down = limoe::ops::build_kernel_map(fine, 2, 2, 1, false, c10::nullopt);
  at::Tensor coarse = at::randn({down.num_out(), 24});
  at::Tensor w2 = at::randn({8, 24, 16});
  at::Tensor via_reverse =
      limoe::ops::sparse_conv3d_mapped(coarse, w2, limoe::ops::reverse(down, fine.size(0)));
  at::Tensor direct = std::get<0>(
      limoe::ops::sparse_conv3d(coarse, down.out_coords, w2, 2, 2, 1, true, fine));
  CHECK(limoe::test::bit_identical(via_reverse, direct));
}

TEST_CASE("sparse conv gradients equal central differences", "[ops][sparse_conv][grad]") {
  at::Tensor fine = random_coords(40, 2, 3, 3);
  struct Case {
    int64_t K, s;
    bool transposed;
  };
  for (const Case& cs : {Case{3, 1, false}, Case{2, 2, false}, Case{3, 2, false},
                         Case{2, 2, true}}) {
    DYNAMIC_SECTION("K " << cs.K << " s " << cs.s << (cs.transposed ? " transposed" : "")) {
      at::Tensor in_coords = fine;
      c10::optional<at::Tensor> out_coords;
      if (cs.transposed) {
        in_coords =
            limoe::ops::build_kernel_map(fine, 1, cs.s, 1, false, c10::nullopt).out_coords;
        out_coords = fine;
      }
      at::Tensor feats = at::randn({in_coords.size(0), 3}, at::kDouble);
      at::Tensor weight = at::randn({cs.K * cs.K * cs.K, 3, 2}, at::kDouble);
      auto f = [&](const std::vector<at::Tensor>& in) {
        return std::get<0>(limoe::ops::sparse_conv3d(in[0], in_coords, in[1], cs.K, cs.s, 1,
                                                     cs.transposed, out_coords));
      };
      CHECK(limoe::test::gradient_error(f, {feats, weight}, 0) < 1e-7);
      CHECK(limoe::test::gradient_error(f, {feats, weight}, 1) < 1e-7);
    }
  }
}

TEST_CASE("sparse conv gradients equal dense conv3d autograd at vector widths",
          "[ops][sparse_conv][grad]") {
  // 20 -> 24 channels run the vector paths and the tails of the tile kernels (float: 16 + 4 and
  // 16 + 8; double: 8 + 8 + 4 and 8 + 8 + 8), which the small central-difference cases miss.
  const int64_t batches = 2, cin = 20, cout = 24;
  at::Tensor fine = random_coords(500, batches);
  struct Case {
    int64_t K, s;
    bool transposed;
  };
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (const Case& cs : {Case{3, 1, false}, Case{2, 2, false}, Case{3, 2, true}}) {
      DYNAMIC_SECTION(dtype << " K " << cs.K << " s " << cs.s
                            << (cs.transposed ? " transposed" : "")) {
        at::Tensor in_coords = fine;
        c10::optional<at::Tensor> given;
        if (cs.transposed) {
          in_coords = limoe::ops::build_kernel_map(fine, 1, cs.s, 1, false, c10::nullopt).out_coords;
          given = fine;
        }
        const int64_t k3 = cs.K * cs.K * cs.K;
        at::Tensor feats = at::randn({in_coords.size(0), cin}, at::kDouble).to(dtype);
        at::Tensor weight = at::randn({k3, cin, cout}, at::kDouble).to(dtype);
        // Ours.
        at::Tensor f1 = feats.clone().requires_grad_(true), w1 = weight.clone().requires_grad_(true);
        auto [out, out_coords] = limoe::ops::sparse_conv3d(f1, in_coords, w1, cs.K, cs.s, 1,
                                                           cs.transposed, given);
        at::Tensor probe = at::randn(out.sizes(), out.options());
        (out * probe).sum().backward();
        // Dense, differentiable: index_add into the grid, conv, index_select back.
        at::Tensor f2 = feats.clone().requires_grad_(true), w2 = weight.clone().requires_grad_(true);
        const int64_t pad = cs.K % 2 ? (cs.K - 1) / 2 : 0;
        const int64_t extent = cs.transposed ? 2 * kHalf / cs.s + 2 + cs.K : 2 * kHalf + cs.K + cs.s;
        const int64_t shift_in = cs.transposed ? kHalf / cs.s : kHalf;
        const int64_t shift_out = cs.transposed ? kHalf : kHalf / cs.s;
        auto flat_index = [&](const at::Tensor& c, int64_t e, int64_t shift) {
          at::Tensor l = c.to(at::kLong);
          return ((l.select(1, 0) * e + l.select(1, 1) + shift) * e + l.select(1, 2) + shift) * e +
                 l.select(1, 3) + shift;
        };
        at::Tensor grid = at::zeros({batches * extent * extent * extent, cin}, f2.options())
                              .index_add(0, flat_index(in_coords, extent, shift_in), f2)
                              .view({batches, extent, extent, extent, cin})
                              .permute({0, 4, 1, 2, 3});
        at::Tensor y = cs.transposed
                           ? at::conv_transpose3d(grid, dense_weight(w2, cs.K, true), {}, cs.s, pad)
                           : at::conv3d(grid, dense_weight(w2, cs.K, false), {}, cs.s, pad);
        const int64_t eo = y.size(2);
        at::Tensor dense_out = y.permute({0, 2, 3, 4, 1})
                                   .reshape({-1, cout})
                                   .index_select(0, flat_index(out_coords, eo, shift_out));
        (dense_out * probe).sum().backward();
        const double tol = dtype == at::kFloat ? 2e-4 : 1e-10;
        CHECK(at::allclose(out, dense_out, tol, tol));
        CHECK(at::allclose(f1.grad(), f2.grad(), tol, tol));
        CHECK(at::allclose(w1.grad(), w2.grad(), tol, tol));
      }
    }
  }
}

TEST_CASE("sparse conv forward and backward are bit-identical for 1 and 2 threads",
          "[ops][sparse_conv][determinism]") {
  at::Tensor fine = random_coords(20000, 2, 30, 30);
  KernelMap sub = limoe::ops::build_kernel_map(fine, 3, 1, 1, false, c10::nullopt);
  KernelMap down = limoe::ops::build_kernel_map(fine, 2, 2, 1, false, c10::nullopt);
  KernelMap up = limoe::ops::reverse(down, fine.size(0));
  for (const KernelMap* m : {&sub, &down, &up}) {
    const int64_t k3 = m->offset_counts.numel();
    const int64_t n_in = m->in_coords.size(0);
    at::Tensor feats = at::randn({n_in, 32});
    at::Tensor weight = at::randn({k3, 32, 40});
    at::Tensor grad = at::randn({m->num_out(), 40});
    auto run = [&] { return conv_forward_backward(feats, weight, grad, *m); };
    auto a = limoe::test::with_threads(1, run);
    auto b = limoe::test::with_threads(2, run);
    auto c = limoe::test::with_threads(2, run);
    CHECK(limoe::test::bit_identical(std::get<0>(a), std::get<0>(b)));
    CHECK(limoe::test::bit_identical(std::get<1>(a), std::get<1>(b)));
    CHECK(limoe::test::bit_identical(std::get<2>(a), std::get<2>(b)));
    CHECK(limoe::test::bit_identical(std::get<2>(b), std::get<2>(c)));
  }
}

TEST_CASE("sparse conv forward and backward are bit-identical under every tile ISA",
          "[ops][sparse_conv][determinism][tile_gemm]") {
  // Forces each ISA this CPU has (scalar always, so CI runs the fallback) through a full
  // sparse_conv3d_mapped forward + backward and compares with the default path, bit for bit.
  // Channel counts cover the column tails: 20 -> 24, 16 -> 40 (float 16 + 8 and 32 + 8).
  at::Tensor fine = random_coords(1500, 2, 10, 10);
  KernelMap sub = limoe::ops::build_kernel_map(fine, 3, 1, 1, false, c10::nullopt);
  KernelMap down = limoe::ops::build_kernel_map(fine, 2, 2, 1, false, c10::nullopt);
  const std::string default_isa = limoe::ops::cpu::tile_fma_isa();
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (auto [cin, cout] : {std::pair<int64_t, int64_t>{20, 24}, {16, 40}}) {
      for (const KernelMap* m : {&sub, &down}) {
        const int64_t k3 = m->offset_counts.numel();
        at::Tensor feats = at::randn({m->in_coords.size(0), cin}, at::kDouble).to(dtype);
        at::Tensor weight = at::randn({k3, cin, cout}, at::kDouble).to(dtype);
        at::Tensor grad = at::randn({m->num_out(), cout}, at::kDouble).to(dtype);
        auto run = [&] { return conv_forward_backward(feats, weight, grad, *m); };
        const auto want = run();
        for (const std::string& isa : limoe::ops::cpu::available_tile_isas()) {
          INFO(dtype << " " << cin << "->" << cout << " K " << (k3 == 27 ? 3 : 2) << " " << isa
                     << " vs default " << default_isa);
          const auto got = limoe::test::with_tile_isa(isa, [&] {
            CHECK(limoe::ops::cpu::tile_fma_isa() == isa);
            return limoe::test::with_threads(2, run);
          });
          CHECK(limoe::test::bit_identical(std::get<0>(got), std::get<0>(want)));
          CHECK(limoe::test::bit_identical(std::get<1>(got), std::get<1>(want)));
          CHECK(limoe::test::bit_identical(std::get<2>(got), std::get<2>(want)));
        }
        CHECK(limoe::ops::cpu::tile_fma_isa() == default_isa);
      }
    }
  }
}

TEST_CASE("bf16 sparse conv: fp32 accumulation within bf16 rounding, deterministic, no autograd",
          "[ops][sparse_conv][bf16]") {
  at::Tensor fine = random_coords(3000, 2, 12, 12);
  KernelMap sub = limoe::ops::build_kernel_map(fine, 3, 1, 1, false, c10::nullopt);
  KernelMap down = limoe::ops::build_kernel_map(fine, 2, 2, 1, false, c10::nullopt);
  std::vector<std::string> isas = {"scalar"};
  if (limoe::ops::cpu_has_bf16()) isas.push_back("avx512");
  for (auto [cin, cout] : {std::pair<int64_t, int64_t>{20, 24}, {64, 64}, {33, 70}}) {
    for (const KernelMap* m : {&sub, &down}) {
      const int64_t k3 = m->offset_counts.numel();
      // bf16 inputs, and the fp32 reference on exactly the same (rounded) values, in double.
      at::Tensor feats = at::randn({m->in_coords.size(0), cin}).to(at::kBFloat16);
      at::Tensor weight = (at::randn({k3, cin, cout}) / std::sqrt(double(cin))).to(at::kBFloat16);
      at::Tensor ref = limoe::ops::sparse_conv3d_mapped(feats.to(at::kDouble),
                                                        weight.to(at::kDouble), *m);
      at::Tensor scale = limoe::ops::sparse_conv3d_mapped(feats.to(at::kDouble).abs(),
                                                          weight.to(at::kDouble).abs(), *m);
      std::vector<at::Tensor> outs;
      for (const std::string& isa : isas) {
        INFO(cin << "->" << cout << " K " << (k3 == 27 ? 3 : 2) << " tile ISA " << isa);
        at::Tensor out = limoe::test::with_tile_isa(isa, [&] {
          at::Tensor one = limoe::test::with_threads(
              1, [&] { return limoe::ops::sparse_conv3d_mapped(feats, weight, *m); });
          at::Tensor two = limoe::test::with_threads(
              2, [&] { return limoe::ops::sparse_conv3d_mapped(feats, weight, *m); });
          CHECK(limoe::test::bit_identical(one, two));
          return two;
        });
        REQUIRE(out.scalar_type() == at::kBFloat16);
        REQUIRE(out.sizes() == ref.sizes());
        // One rounding to bf16 (half an ulp: 2^-8 relative) plus fp32 accumulation error.
        at::Tensor err = (out.to(at::kDouble) - ref).abs();
        at::Tensor bound = ref.abs() * std::ldexp(1.0, -8) + scale * 1e-5 + 1e-30;
        CHECK((err <= bound).all().item<bool>());
        outs.push_back(out);
      }
      // The kernels differ at most by the fp32 accumulation (denormals, pair order): within one
      // bf16 ulp of each other.
      for (size_t i = 1; i < outs.size(); ++i) {
        at::Tensor d = (outs[i].to(at::kDouble) - outs[0].to(at::kDouble)).abs();
        CHECK((d <= ref.abs() * std::ldexp(1.0, -7) + scale * 1e-5 + 1e-30).all().item<bool>());
      }
    }
  }
  // Inference only: with grad required it refuses; under NoGradGuard it runs.
  at::Tensor f = at::randn({sub.in_coords.size(0), 8}).to(at::kBFloat16).requires_grad_(true);
  at::Tensor w = at::randn({27, 8, 8}).to(at::kBFloat16);
  LIMOE_REQUIRE_THROWS_WITH_ALL(limoe::ops::sparse_conv3d_mapped(f, w, sub), "bfloat16",
                                "inference only");
  {
    at::NoGradGuard no_grad;
    CHECK(limoe::ops::sparse_conv3d_mapped(f, w, sub).scalar_type() == at::kBFloat16);
  }
  LIMOE_REQUIRE_THROWS_WITH_ALL(limoe::ops::sparse_conv3d_mapped(f.detach(), w.to(at::kFloat), sub),
                                "weight dtype");
}

TEST_CASE("sparse conv handles empty inputs", "[ops][sparse_conv]") {
  at::Tensor none = at::empty({0, 4}, at::kInt);
  auto [out, oc] = limoe::ops::sparse_conv3d(at::randn({0, 3}), none, at::randn({27, 3, 5}), 3,
                                             1, 1, false, c10::nullopt);
  CHECK(out.sizes() == at::IntArrayRef({0, 5}));
  CHECK(oc.size(0) == 0);
  // Outputs with no neighbour at all get 0.
  at::Tensor c = at::tensor({0, 0, 0, 0, 0, 10, 10, 10}, at::kInt).view({2, 4});
  at::Tensor f = at::randn({2, 2});
  auto [o2, oc2] = limoe::ops::sparse_conv3d(f, c, at::randn({8, 2, 3}), 2, 2, 1, false,
                                             c10::nullopt);
  CHECK(o2.size(0) == 2);
  at::Tensor x = f.clone().requires_grad_(true);
  at::Tensor w = at::zeros({1, 2, 3}).requires_grad_(true);
  at::Tensor o3 = limoe::ops::sparse_conv3d_mapped(x, w, at::empty({0}, at::kInt),
                                                   at::empty({0}, at::kInt),
                                                   at::zeros({1}, at::kLong), 4);
  CHECK(at::equal(o3, at::zeros({4, 3})));
  o3.sum().backward();
  CHECK(at::equal(x.grad(), at::zeros({2, 2})));
  CHECK(at::equal(w.grad(), at::zeros({1, 2, 3})));
}

TEST_CASE("sparse conv rejects bad input, naming the argument", "[ops][sparse_conv][errors]") {
  using limoe::ops::sparse_conv3d;
  using limoe::ops::sparse_conv3d_mapped;
  at::Tensor c = random_coords(30, 1, 3, 3);
  const int64_t n = c.size(0);
  at::Tensor f = at::randn({n, 4});
  at::Tensor w = at::randn({27, 4, 6});
  LIMOE_REQUIRE_THROWS_WITH_ALL(sparse_conv3d(at::randn({n + 1, 4}), c, w, 3, 1, 1, false,
                                              c10::nullopt),
                                "same N");
  LIMOE_REQUIRE_THROWS_WITH_ALL(sparse_conv3d(f, c, at::randn({8, 4, 6}), 3, 1, 1, false,
                                              c10::nullopt),
                                "weight", "K^3 = 27");
  LIMOE_REQUIRE_THROWS_WITH_ALL(sparse_conv3d(f, c, w.to(at::kDouble), 3, 1, 1, false,
                                              c10::nullopt),
                                "weight dtype");
  LIMOE_REQUIRE_THROWS_WITH_ALL(sparse_conv3d(f, c, at::randn({27, 5, 6}), 3, 1, 1, false,
                                              c10::nullopt),
                                "weight", "[*, 4, *]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(sparse_conv3d(f.to(at::kInt), c, w, 3, 1, 1, false,
                                              c10::nullopt),
                                "feats", "float32 or float64");
  LIMOE_REQUIRE_THROWS_WITH_ALL(sparse_conv3d(f, c, w, 3, -1, 1, false, c10::nullopt), "stride");
  KernelMap m = limoe::ops::build_kernel_map(c, 3, 1, 1, false, c10::nullopt);
  LIMOE_REQUIRE_THROWS_WITH_ALL(
      sparse_conv3d_mapped(f.slice(0, 0, 2), w, m), "in_index", "outside [0, 2)");
  LIMOE_REQUIRE_THROWS_WITH_ALL(
      sparse_conv3d_mapped(f, w, m.in_index, m.out_index, m.offset_counts, 1), "out_index",
      "num_out");
  LIMOE_REQUIRE_THROWS_WITH_ALL(
      sparse_conv3d_mapped(f, w, m.in_index, m.out_index, m.offset_counts + 1, n), "offset_counts",
      "sum");
  LIMOE_REQUIRE_THROWS_WITH_ALL(
      sparse_conv3d_mapped(f, w, m.in_index.to(at::kFloat), m.out_index, m.offset_counts, n),
      "in_index", "int32 or int64");
  LIMOE_REQUIRE_THROWS_WITH_ALL(
      sparse_conv3d_mapped(f, w, m.in_index, m.out_index.slice(0, 1), m.offset_counts, n),
      "same P");
  LIMOE_REQUIRE_THROWS_WITH_ALL(
      sparse_conv3d_mapped(f, at::randn({8, 4, 6}), m.in_index, m.out_index, m.offset_counts, n),
      "offset_counts", "K^3");
}

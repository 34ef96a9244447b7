// SparseTensor cache and SparseConv3d (+ transposed) against dense torch conv3d references.
#include <torch/torch.h>

#include "backbones/sparse_modules.h"
#include "backbones/sparse_tensor.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace bb = limoe::backbones;

namespace {

// Random unique voxels inside [0, g)^3 of one scan, sorted by (x, y, z) like the ops return them.
at::Tensor random_coords(int64_t n, int64_t g) {
  at::Tensor lin = torch::randperm(g * g * g, torch::kLong).slice(0, 0, n);
  lin = std::get<0>(lin.sort());
  at::Tensor x = lin.div(g * g, "floor"), y = lin.div(g, "floor").remainder(g), z = lin.remainder(g);
  return torch::stack({torch::zeros_like(x), x, y, z}, 1).to(torch::kInt);
}

// Features scattered into a dense [1, C, g, g, g] grid.
at::Tensor to_dense(const at::Tensor& feats, const at::Tensor& coords, int64_t g) {
  at::Tensor d = torch::zeros({g, g, g, feats.size(1)}, feats.options());
  at::Tensor c = coords.to(torch::kLong);
  d.index_put_({c.select(1, 1), c.select(1, 2), c.select(1, 3)}, feats);
  return d.permute({3, 0, 1, 2}).unsqueeze(0);
}

at::Tensor read_dense(const at::Tensor& dense, const at::Tensor& coords) {
  at::Tensor c = coords.to(torch::kLong);
  at::Tensor d = dense.squeeze(0).permute({1, 2, 3, 0});
  return d.index({c.select(1, 1), c.select(1, 2), c.select(1, 3)});
}

// [K^3, Cin, Cout] -> conv3d's [Cout, Cin, K, K, K].
at::Tensor dense_weight(const at::Tensor& w, int64_t k) {
  return w.view({k, k, k, w.size(1), w.size(2)}).permute({4, 3, 0, 1, 2}).contiguous();
}

}  // namespace

TEST_CASE("SparseConv3d equals dense conv3d, down and transposed reuse the cache", "[backbones][sparse]") {
  torch::manual_seed(3);
  const int64_t g = 8, cin = 3, cout = 5;
  at::Tensor coords = random_coords(60, g);
  at::Tensor feats = torch::randn({60, cin});
  bb::ForwardStats stats;
  bb::SparseTensor x = bb::SparseTensor::create(feats, coords, &stats);

  // Submanifold 3x3x3: dense conv3d with padding 1, read at the input coordinates.
  bb::SparseConv3d sub(bb::SparseConv3dOptions(cin, cout, 3));
  REQUIRE(sub->weight.sizes() == torch::IntArrayRef({27, cin, cout}));
  bb::SparseTensor y = sub(x);
  at::Tensor ref = read_dense(torch::conv3d(to_dense(feats, coords, g), dense_weight(sub->weight, 3), {}, 1, 1), coords);
  CHECK(y.stride == 1);
  CHECK(torch::allclose(y.feats, ref, 1e-5, 1e-5));

  // Dilation 2 as well.
  bb::SparseConv3d dil(bb::SparseConv3dOptions(cin, cout, 3).dilation(2));
  ref = read_dense(torch::conv3d(to_dense(feats, coords, g), dense_weight(dil->weight, 3), {}, 1, 2, 2), coords);
  CHECK(torch::allclose(dil(x).feats, ref, 1e-5, 1e-5));

  // Down k2 s2: dense conv3d stride 2, read at the coarse coordinates.
  bb::SparseConv3d down(bb::SparseConv3dOptions(cin, cout, 2).stride(2));
  bb::SparseTensor z = down(x);
  CHECK(z.stride == 2);
  at::Tensor expect_coarse = coords.clone();
  expect_coarse.slice(1, 1, 4).div_(2, "floor");
  expect_coarse = std::get<0>(torch::unique_dim(expect_coarse, 0));
  REQUIRE(torch::equal(z.coords, expect_coarse));
  ref = read_dense(torch::conv3d(to_dense(feats, coords, g), dense_weight(down->weight, 2), {}, 2), z.coords);
  CHECK(torch::allclose(z.feats, ref, 1e-5, 1e-5));

  // Transposed k2 s2 back onto the fine coordinates: dense conv_transpose3d.
  const int64_t built_before = stats.kernel_maps_built;
  bb::SparseConv3d up(bb::SparseConv3dOptions(cout, cin, 2).stride(2).transposed(true));
  bb::SparseTensor u = up(z);
  CHECK(u.stride == 1);
  CHECK(torch::equal(u.coords, coords));
  CHECK(stats.kernel_maps_built == built_before);  // mirrored the down conv's map
  at::Tensor wt = up->weight.view({2, 2, 2, cout, cin}).permute({3, 4, 0, 1, 2}).contiguous();
  ref = read_dense(torch::conv_transpose3d(to_dense(z.feats, z.coords, g / 2), wt, {}, 2), coords);
  CHECK(torch::allclose(u.feats, ref, 1e-5, 1e-5));

  // The same submanifold geometry at the same level reuses its map.
  const int64_t reused = stats.kernel_maps_reused;
  bb::SparseConv3d sub2(bb::SparseConv3dOptions(cin, 2, 3));
  sub2(x);
  CHECK(stats.kernel_maps_reused == reused + 1);
  CHECK(x.cache->num_kernel_maps() == 4);  // sub, dilated, down, transposed
  CHECK(stats.multiply_adds > 0);
}

TEST_CASE("sparse conv gradients match a dense conv3d's", "[backbones][sparse]") {
  torch::manual_seed(4);
  const int64_t g = 6;
  at::Tensor coords = random_coords(30, g);
  at::Tensor feats = torch::randn({30, 2}, torch::requires_grad());
  bb::SparseConv3d conv(bb::SparseConv3dOptions(2, 3, 3));
  at::Tensor w = torch::randn({3, 30});
  conv(bb::SparseTensor::create(feats, coords)).feats.mul(w.t()).sum().backward();
  at::Tensor gw = conv->weight.grad().clone(), gf = feats.grad().clone();
  at::Tensor f2 = feats.detach().clone().requires_grad_(true);
  at::Tensor dw = dense_weight(conv->weight.detach(), 3).requires_grad_(true);
  read_dense(torch::conv3d(to_dense(f2, coords, g), dw, {}, 1, 1), coords).mul(w.t()).sum().backward();
  CHECK(torch::allclose(gf, f2.grad(), 1e-4, 1e-5));
  CHECK(torch::allclose(dense_weight(gw, 3), dw.grad(), 1e-4, 1e-5));
}

TEST_CASE("BasicBlock keeps coordinates and projects channels", "[backbones][sparse]") {
  torch::manual_seed(5);
  at::Tensor coords = random_coords(40, 6);
  bb::SparseTensor x = bb::SparseTensor::create(torch::randn({40, 4}), coords);
  bb::SparseBasicBlock same(4, 4, bb::NormOptions{});
  bb::SparseBasicBlock proj(4, 6, bb::NormOptions{});
  CHECK(!same->down_conv);
  CHECK(proj->down_conv);
  bb::SparseTensor y = proj(x);
  CHECK(y.feats.sizes() == torch::IntArrayRef({40, 6}));
  CHECK(torch::equal(y.coords, coords));
  CHECK(y.feats.min().item<float>() >= 0);  // ends in ReLU
  // With both convs zeroed and BN in eval (identity at init), the block is ReLU(x).
  same->eval();
  {
    torch::NoGradGuard ng;
    same->conv1->weight.zero_();
    same->conv2->weight.zero_();
  }
  CHECK(torch::allclose(same(x).feats, torch::relu(x.feats), 1e-5, 1e-5));
}

TEST_CASE("lookup_coords finds rows like a linear search", "[backbones][sparse]") {
  torch::manual_seed(6);
  at::Tensor table = random_coords(50, 7);
  table.select(1, 0).copy_(torch::randint(0, 2, {50}, torch::kInt));
  at::Tensor query = torch::cat({table.index_select(0, torch::randperm(50).slice(0, 0, 20)),
                                 torch::tensor({{0, 9, 9, 9}, {3, 0, 0, 0}}, torch::kInt)});
  at::Tensor got = bb::lookup_coords(query, table);
  for (int64_t i = 0; i < query.size(0); ++i) {
    int64_t expect = -1;
    for (int64_t r = 0; r < table.size(0); ++r)
      if (torch::equal(table[r], query[i])) expect = r;
    CHECK(got[i].item<int64_t>() == expect);
  }
}

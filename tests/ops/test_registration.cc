// Every schema of docs/architecture.md §5 is registered with the expected signature, a CPU kernel and (when
// differentiable) an Autograd kernel; the public wrapper equals a direct call of the CPU kernel.
#include <ATen/ATen.h>
#include <ATen/core/dispatch/Dispatcher.h>

#include <sstream>

#include "ops/cpu/kernels.h"
#include "ops/ops.h"
#include "tests/ops/op_test_utils.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

struct Expected {
  const char* name;
  const char* schema;
  bool cpu;        // own CPU kernel (false: composite of other ops)
  bool autograd;   // own Autograd kernel
};

const Expected kSchemas[] = {
    {"limoe::voxelize",
     "limoe::voxelize(Tensor points_xyz, Tensor batch, float[3] voxel_size) -> (Tensor, Tensor)",
     true, false},
    {"limoe::range_project",
     "limoe::range_project(Tensor points_xyz, int H, int W, float fov_up_deg, float "
     "fov_down_deg) -> (Tensor rows, Tensor cols, Tensor depth)",
     true, false},
    {"limoe::scatter_reduce",
     "limoe::scatter_reduce(Tensor src, Tensor index, int size, str reduce) -> Tensor", true,
     true},
    {"limoe::scatter_max",
     "limoe::scatter_max(Tensor src, Tensor index, int size) -> (Tensor out, Tensor argmax)",
     true, true},
    {"limoe::segment_mean",
     "limoe::segment_mean(Tensor feats, Tensor segment_ids, int num_segments) -> Tensor", true,
     true},
    {"limoe::devoxelize",
     "limoe::devoxelize(Tensor voxel_feats, Tensor voxel_coords, Tensor points, Tensor batch) "
     "-> Tensor",
     true, true},
    {"limoe::build_kernel_map",
     "limoe::build_kernel_map(Tensor coords, int kernel, int stride, int dilation, bool "
     "transposed, Tensor? out_coords) -> (Tensor out_coords, Tensor in_index, Tensor out_index, "
     "Tensor offset_counts)",
     true, false},
    {"limoe::sparse_conv3d_mapped",
     "limoe::sparse_conv3d_mapped(Tensor feats, Tensor weight, Tensor in_index, Tensor "
     "out_index, Tensor offset_counts, int num_out) -> Tensor",
     true, true},
    {"limoe::dense_linear",
     "limoe::dense_linear(Tensor[] inputs, Tensor weight, Tensor? bias) -> Tensor", true, true},
    {"limoe::sparse_conv3d",
     "limoe::sparse_conv3d(Tensor feats, Tensor coords, Tensor weight, int kernel, int stride, "
     "int dilation, bool transposed, Tensor? out_coords) -> (Tensor out_feats, Tensor "
     "out_coords)",
     false, false},
};

}  // namespace

TEST_CASE("every limoe schema is registered with its kernels", "[ops][registration]") {
  for (const Expected& e : kSchemas) {
    DYNAMIC_SECTION(e.name) {
      auto handle = c10::Dispatcher::singleton().findSchema({e.name, ""});
      REQUIRE(handle.has_value());
      std::ostringstream os;
      os << handle->schema();
      CHECK(os.str() == e.schema);
      CHECK(handle->hasKernelForDispatchKey(c10::DispatchKey::CPU) == e.cpu);
      CHECK(handle->hasKernelForDispatchKey(c10::DispatchKey::Autograd) == e.autograd);
      if (!e.cpu)
        CHECK(handle->hasKernelForDispatchKey(c10::DispatchKey::CompositeImplicitAutograd));
    }
  }
  auto version = c10::Dispatcher::singleton().findSchema({"limoe::library_version", ""});
  REQUIRE(version.has_value());
  CHECK(version->typed<std::string()>().call() == limoe::ops::library_version());
}

TEST_CASE("dispatcher calls equal direct CPU kernel calls", "[ops][registration]") {
  namespace cpu = limoe::ops::cpu;
  namespace ops = limoe::ops;
  using limoe::test::bit_identical;
  at::Tensor pts = at::randn({500, 3}) * 4;
  at::Tensor batch = at::randint(0, 2, {500}, at::kLong);
  {
    auto [c1, i1] = ops::voxelize(pts, batch, {0.5, 0.5, 0.5});
    const double size[3] = {0.5, 0.5, 0.5};
    auto [c2, i2] = cpu::voxelize_cpu(pts, batch, size);
    CHECK(bit_identical(c1, c2));
    CHECK(bit_identical(i1, i2));
  }
  {
    auto a = ops::range_project(pts, 32, 480, 10, -30);
    auto b = cpu::range_project_cpu(pts, 32, 480, 10, -30);
    CHECK(bit_identical(std::get<0>(a), std::get<0>(b)));
    CHECK(bit_identical(std::get<1>(a), std::get<1>(b)));
    CHECK(bit_identical(std::get<2>(a), std::get<2>(b)));
  }
  at::Tensor feats = at::randn({500, 6});
  at::Tensor index = at::randint(0, 40, {500}, at::kLong);
  for (const char* reduce : {"sum", "mean", "max"})
    CHECK(bit_identical(ops::scatter_reduce(feats, index, 40, reduce),
                        cpu::scatter_reduce_cpu(feats, index, 40, reduce)));
  CHECK(bit_identical(std::get<1>(ops::scatter_max(feats, index, 40)),
                      std::get<1>(cpu::scatter_max_cpu(feats, index, 40))));
  CHECK(bit_identical(ops::segment_mean(feats, index - 3, 40),
                      cpu::segment_mean_cpu(feats, index - 3, 40)));
  {
    auto [coords, inv] = ops::voxelize(pts, batch, {1, 1, 1});
    auto a = ops::build_kernel_map(coords, 3, 2, 1, false, c10::nullopt);
    auto b = cpu::build_kernel_map_cpu(coords, 3, 2, 1, false, c10::nullopt);
    CHECK(bit_identical(a.out_coords, std::get<0>(b)));
    CHECK(bit_identical(a.in_index, std::get<1>(b)));
    CHECK(bit_identical(a.out_index, std::get<2>(b)));
    CHECK(bit_identical(a.offset_counts, std::get<3>(b)));
    at::Tensor cf = at::randn({coords.size(0), 5});
    at::Tensor w = at::randn({27, 5, 7});
    CHECK(bit_identical(ops::sparse_conv3d_mapped(cf, w, a),
                        cpu::sparse_conv3d_mapped_cpu(cf, w, a.in_index, a.out_index,
                                                      a.offset_counts, a.num_out())));
  }
  {
    auto [coords, inv] = ops::voxelize(pts, batch, {1, 1, 1});
    at::Tensor vf = at::randn({coords.size(0), 4});
    at::Tensor p = pts + 0.3;
    CHECK(bit_identical(ops::devoxelize(vf, coords, p, batch),
                        cpu::devoxelize_cpu(vf, coords, p, batch)));
  }
}

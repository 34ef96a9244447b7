// Schemas and dispatcher wrappers of limoe::build_kernel_map and limoe::sparse_conv3d_mapped,
// and KernelMap helpers (kernels: cpu/kernel_map_kernel.cc, cpu/sparse_conv_kernel.cc,
// autograd/sparse_conv_autograd.cc).
#include "ops/kernel_map.h"

#include <ATen/ATen.h>
#include <ATen/core/dispatch/Dispatcher.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <numeric>

#include "ops/cpu/tile_gemm.h"

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def(
      "build_kernel_map(Tensor coords, int kernel, int stride, int dilation, bool transposed, "
      "Tensor? out_coords) -> (Tensor out_coords, Tensor in_index, Tensor out_index, Tensor "
      "offset_counts)");
  m.def(
      "sparse_conv3d_mapped(Tensor feats, Tensor weight, Tensor in_index, Tensor out_index, "
      "Tensor offset_counts, int num_out) -> Tensor");
}

int64_t KernelMap::num_out() const {
  TORCH_CHECK(out_coords.defined(),
              "KernelMap::num_out: out_coords is undefined (a reversed map of a hand-made map "
              "needs its out_coords set by the caller)");
  return out_coords.size(0);
}

std::array<int64_t, 3> kernel_offset(int64_t k, int64_t kernel, int64_t dilation) {
  const int64_t centre = kernel % 2 == 1 ? (kernel - 1) / 2 : 0;
  const int64_t i = k / (kernel * kernel), j = (k / kernel) % kernel, l = k % kernel;
  return {(i - centre) * dilation, (j - centre) * dilation, (l - centre) * dilation};
}

KernelMap build_kernel_map(const at::Tensor& coords, int64_t kernel, int64_t stride,
                           int64_t dilation, bool transposed,
                           const c10::optional<at::Tensor>& out_coords) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("limoe::build_kernel_map", "")
          .typed<std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor>(
              const at::Tensor&, int64_t, int64_t, int64_t, bool,
              const c10::optional<at::Tensor>&)>();
  auto [oc, in_index, out_index, counts] =
      op.call(coords, kernel, stride, dilation, transposed, out_coords);
  KernelMap map;
  map.out_coords = oc;
  map.in_index = in_index;
  map.out_index = out_index;
  map.offset_counts = counts;
  map.in_coords = coords;
  return map;
}

KernelMap reverse(const KernelMap& down_map, int64_t num_in) {
  constexpr const char* kOp = "limoe::ops::reverse";
  TORCH_CHECK(down_map.in_index.defined() && down_map.out_index.defined() &&
                  down_map.offset_counts.defined(),
              kOp, ": down_map has undefined index tensors");
  TORCH_CHECK(num_in >= 0, kOp, ": num_in must be >= 0, got ", num_in);
  TORCH_CHECK(!down_map.in_coords.defined() || down_map.in_coords.size(0) == num_in, kOp,
              ": num_in = ", num_in, " but down_map.in_coords has ", down_map.in_coords.size(0),
              " rows");
  const at::Tensor new_in = down_map.out_index.to(at::kInt).contiguous();
  const at::Tensor new_out = down_map.in_index.to(at::kInt).contiguous();
  const at::Tensor counts = down_map.offset_counts.to(at::kLong).contiguous();
  const int64_t k3 = counts.numel();
  std::vector<int64_t> start(k3 + 1, 0);
  for (int64_t k = 0; k < k3; ++k) start[k + 1] = start[k] + counts.data_ptr<int64_t>()[k];
  TORCH_CHECK(start[k3] == new_in.numel(), kOp, ": offset_counts sum to ", start[k3], " but ",
              new_in.numel(), " pairs are given");
  at::Tensor in_sorted = at::empty_like(new_in);
  at::Tensor out_sorted = at::empty_like(new_out);
  const int32_t* ni = new_in.data_ptr<int32_t>();
  const int32_t* no = new_out.data_ptr<int32_t>();
  int32_t* si = in_sorted.data_ptr<int32_t>();
  int32_t* so = out_sorted.data_ptr<int32_t>();
  // Each offset sorted by its new output. Maps of sorted coordinates are monotone, so this is
  // usually a copy; a stable sort keeps any other map deterministic.
  at::parallel_for(0, k3, 1, [&](int64_t kb, int64_t ke) {
    std::vector<int64_t> order;
    for (int64_t k = kb; k < ke; ++k) {
      const int64_t s = start[k], e = start[k + 1];
      if (std::is_sorted(no + s, no + e)) {
        std::copy(ni + s, ni + e, si + s);
        std::copy(no + s, no + e, so + s);
        continue;
      }
      order.resize(e - s);
      std::iota(order.begin(), order.end(), s);
      std::stable_sort(order.begin(), order.end(),
                       [&](int64_t a, int64_t b) { return no[a] < no[b]; });
      for (int64_t p = s; p < e; ++p) {
        si[p] = ni[order[p - s]];
        so[p] = no[order[p - s]];
      }
    }
  });
  KernelMap map;
  map.out_coords = down_map.in_coords;
  map.in_coords = down_map.out_coords;
  map.in_index = in_sorted;
  map.out_index = out_sorted;
  map.offset_counts = counts;
  return map;
}

at::Tensor sparse_conv3d_mapped(const at::Tensor& feats, const at::Tensor& weight,
                                const at::Tensor& in_index, const at::Tensor& out_index,
                                const at::Tensor& offset_counts, int64_t num_out) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("limoe::sparse_conv3d_mapped", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&,
                                               const at::Tensor&, const at::Tensor&,
                                               const at::Tensor&, int64_t)>();
  return op.call(feats, weight, in_index, out_index, offset_counts, num_out);
}

at::Tensor sparse_conv3d_mapped(const at::Tensor& feats, const at::Tensor& weight,
                                const KernelMap& map) {
  return sparse_conv3d_mapped(feats, weight, map.in_index, map.out_index, map.offset_counts,
                              map.num_out());
}

bool cpu_has_bf16() { return cpu::cpu_has_bf16(); }

}  // namespace limoe::ops

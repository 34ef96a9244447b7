// SparseTensor and its kernel-map cache.
#include "backbones/sparse_tensor.h"

#include <ATen/ATen.h>

#include <chrono>
#include <stdexcept>
#include <string>

namespace limoe::backbones {

const at::Tensor& CoordinateCache::coords(int64_t tensor_stride) const {
  auto it = coords_.find(tensor_stride);
  if (it == coords_.end())
    throw std::runtime_error("SparseTensor cache: no coordinates at tensor stride " +
                             std::to_string(tensor_stride) +
                             " (a transposed conv needs the matching down conv to run first)");
  return it->second;
}

void CoordinateCache::set_coords(int64_t tensor_stride, const at::Tensor& coords) {
  coords_.emplace(tensor_stride, coords);  // first writer wins: every producer gives the same set
}

const ops::KernelMap& CoordinateCache::kernel_map(const KernelMapKey& key) {
  auto it = maps_.find(key);
  if (it != maps_.end()) {
    if (stats_) ++stats_->kernel_maps_reused;
    return it->second;
  }
  TORCH_CHECK(key.kernel >= 1 && key.stride >= 1 && key.dilation >= 1,
              "SparseConv3d: kernel, stride and dilation must be >= 1");
  auto t0 = std::chrono::steady_clock::now();
  ops::KernelMap map;
  bool reused = false;
  if (!key.transposed) {
    map = ops::build_kernel_map(coords(key.tensor_stride), key.kernel, key.stride, key.dilation,
                                false, c10::nullopt);
    if (key.stride > 1) set_coords(key.tensor_stride * key.stride, map.out_coords);
  } else {
    TORCH_CHECK(key.tensor_stride % key.stride == 0, "transposed SparseConv3d: tensor stride ",
                key.tensor_stride, " is not divisible by the conv stride ", key.stride);
    const int64_t fine_stride = key.tensor_stride / key.stride;
    const at::Tensor& fine = coords(fine_stride);
    KernelMapKey down{fine_stride, key.kernel, key.stride, key.dilation, false};
    auto dit = maps_.find(down);
    if (dit != maps_.end()) {
      map = ops::reverse(dit->second, fine.size(0));
      map.out_coords = fine;
      reused = true;
    } else {
      map = ops::build_kernel_map(coords(key.tensor_stride), key.kernel, key.stride, key.dilation,
                                  true, fine);
    }
  }
  if (stats_) {
    stats_->kernel_map_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (reused) {
      ++stats_->kernel_maps_reused;
    } else {
      ++stats_->kernel_maps_built;
      stats_->kernel_map_pairs += map.in_index.numel();
    }
  }
  return maps_.emplace(key, std::move(map)).first->second;
}

SparseTensor SparseTensor::create(const at::Tensor& feats, const at::Tensor& coords,
                                  ForwardStats* stats) {
  TORCH_CHECK(feats.dim() == 2, "SparseTensor: feats must be [M, C], got ", feats.sizes());
  TORCH_CHECK(coords.dim() == 2 && coords.size(1) == 4 && coords.scalar_type() == at::kInt,
              "SparseTensor: coords must be [M, 4] int32, got ", coords.sizes(), " ",
              coords.scalar_type());
  TORCH_CHECK(coords.size(0) == feats.size(0), "SparseTensor: ", feats.size(0),
              " feature rows for ", coords.size(0), " coordinates");
  SparseTensor t;
  t.feats = feats;
  t.coords = coords.contiguous();
  t.stride = 1;
  t.cache = std::make_shared<CoordinateCache>(stats);
  t.cache->set_coords(1, t.coords);
  return t;
}

SparseTensor SparseTensor::with_feats(const at::Tensor& new_feats) const {
  TORCH_CHECK(new_feats.dim() == 2 && new_feats.size(0) == coords.size(0),
              "SparseTensor::with_feats: expected ", coords.size(0), " rows, got ",
              new_feats.sizes());
  SparseTensor t = *this;
  t.feats = new_feats;
  return t;
}

at::Tensor lookup_coords(const at::Tensor& query, const at::Tensor& table) {
  TORCH_CHECK(query.dim() == 2 && query.size(1) == 4 && table.dim() == 2 && table.size(1) == 4,
              "lookup_coords: query and table must be [., 4]");
  if (query.size(0) == 0) return at::empty({0}, query.options().dtype(at::kLong));
  if (table.size(0) == 0) return at::full({query.size(0)}, -1, query.options().dtype(at::kLong));
  at::Tensor q = query.to(at::kLong);
  at::Tensor t = table.to(at::kLong);
  // Pack (b, x, y, z) into one int64 with field widths from the joint maximum: exact and
  // order-preserving for non-negative coordinates.
  at::Tensor both = at::cat({q, t}, 0);
  TORCH_CHECK(both.min().item<int64_t>() >= 0, "lookup_coords: coordinates must be >= 0");
  at::Tensor mx = std::get<0>(both.max(0)) + 1;
  auto m = mx.accessor<int64_t, 1>();
  TORCH_CHECK(static_cast<double>(m[0]) * m[1] * m[2] * m[3] < 9.0e18,
              "lookup_coords: coordinate range too large to pack");
  auto pack = [&](const at::Tensor& c) {
    return ((c.select(1, 0) * m[1] + c.select(1, 1)) * m[2] + c.select(1, 2)) * m[3] +
           c.select(1, 3);
  };
  at::Tensor tk = pack(t);
  at::Tensor qk = pack(q);
  auto sorted = tk.sort();
  at::Tensor sk = std::get<0>(sorted);
  at::Tensor order = std::get<1>(sorted);
  at::Tensor pos = at::searchsorted(sk, qk).clamp_max(sk.size(0) - 1);
  at::Tensor found = sk.index_select(0, pos).eq(qk);
  return at::where(found, order.index_select(0, pos), at::full_like(pos, -1));
}

SparseTensor sparse_cat(const SparseTensor& a, const SparseTensor& b) {
  TORCH_CHECK(a.stride == b.stride && a.size() == b.size(),
              "sparse_cat: tensors differ in stride or size (", a.stride, "/", b.stride, ", ",
              a.size(), "/", b.size(), ")");
  return a.with_feats(at::cat({a.feats, b.feats}, 1));
}

}  // namespace limoe::backbones

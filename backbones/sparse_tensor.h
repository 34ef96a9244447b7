// SparseTensor: voxel features + int32 coordinates + tensor stride, sharing one cache of kernel
// maps per forward pass. Not for: the convolution arithmetic (ops/sparse_conv.h) or nn modules
// (backbones/sparse_modules.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <memory>
#include <tuple>

#include "backbones/backbone.h"
#include "ops/kernel_map.h"

namespace limoe::backbones {

// Everything that defines a kernel map: the input's tensor stride and the conv's geometry.
struct KernelMapKey {
  int64_t tensor_stride = 1;  // stride of the input tensor (1 = finest voxels)
  int64_t kernel = 3;
  int64_t stride = 1;
  int64_t dilation = 1;
  bool transposed = false;

  bool operator<(const KernelMapKey& o) const {
    return std::tie(tensor_stride, kernel, stride, dilation, transposed) <
           std::tie(o.tensor_stride, o.kernel, o.stride, o.dilation, o.transposed);
  }
};

// Coordinates per tensor stride and kernel maps per KernelMapKey, shared by every SparseTensor
// derived from one input (one scan batch, one forward). Built lazily, never global.
class CoordinateCache {
 public:
  explicit CoordinateCache(ForwardStats* stats = nullptr) : stats_(stats) {}

  // [M, 4] int32 coordinates at `tensor_stride`; throws when that level was never produced.
  const at::Tensor& coords(int64_t tensor_stride) const;
  bool has_coords(int64_t tensor_stride) const { return coords_.count(tensor_stride) > 0; }
  void set_coords(int64_t tensor_stride, const at::Tensor& coords);

  // The map of a conv with `key` applied to the level `key.tensor_stride`. A strided conv
  // records its output level; a transposed conv targets the level tensor_stride / stride and
  // mirrors the matching down conv's map (ops::reverse) when that one is cached.
  const ops::KernelMap& kernel_map(const KernelMapKey& key);

  int64_t num_kernel_maps() const { return static_cast<int64_t>(maps_.size()); }
  ForwardStats* stats() const { return stats_; }

 private:
  std::map<int64_t, at::Tensor> coords_;
  std::map<KernelMapKey, ops::KernelMap> maps_;
  ForwardStats* stats_;
};

// Features on sparse voxels. Copies are cheap and share the cache.
struct SparseTensor {
  at::Tensor feats;   // [M, C] float32
  at::Tensor coords;  // [M, 4] int32 (batch, x, y, z) in units of this tensor's stride
  int64_t stride = 1;
  std::shared_ptr<CoordinateCache> cache;

  // A new root tensor (stride 1) with a fresh cache.
  static SparseTensor create(const at::Tensor& feats, const at::Tensor& coords,
                             ForwardStats* stats = nullptr);
  // Same coordinates and cache, other features.
  SparseTensor with_feats(const at::Tensor& new_feats) const;
  int64_t size() const { return feats.size(0); }
  int64_t channels() const { return feats.size(1); }
};

// Row of each query coordinate in `table` (both [., 4] int32, non-negative x, y, z), -1 when
// absent. Used to send points to the voxels of a coarser level (SPVCNN's point_to_voxel).
at::Tensor lookup_coords(const at::Tensor& query, const at::Tensor& table);

// Feature-wise concatenation of two tensors on the same coordinates ([a, b] order).
SparseTensor sparse_cat(const SparseTensor& a, const SparseTensor& b);

}  // namespace limoe::backbones

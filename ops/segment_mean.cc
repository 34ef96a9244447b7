// Schema and dispatcher wrapper of limoe::segment_mean (kernels: cpu/segment_mean_kernel.cc,
// autograd/segment_mean_autograd.cc).
#include "ops/segment_mean.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def("segment_mean(Tensor feats, Tensor segment_ids, int num_segments) -> Tensor");
}

at::Tensor segment_mean(const at::Tensor& feats, const at::Tensor& segment_ids,
                        int64_t num_segments) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("limoe::segment_mean", "")
          .typed<at::Tensor(const at::Tensor&, const at::Tensor&, int64_t)>();
  return op.call(feats, segment_ids, num_segments);
}

}  // namespace limoe::ops

// Grow-only per-thread scratch buffers for the kernels' temporaries. Fresh memory costs a page
// fault per 4 KiB on these VMs (docs/toolchain.md trap 9), so buffers that every call needs again are
// kept by the thread that asked for them. Not for: outputs (those are tensors the caller owns).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace limoe::ops::detail {

// Named slots so that nested users in one thread never share a buffer.
enum class ScratchSlot : int {
  kNeighbours = 0,   // kernel map: [num_out, K^3] int32 neighbour table
  kHashInput,        // kernel map / devoxelize: slots of the input-coordinate table
  kHashOutput,       // kernel map: de-duplication of down-sampled coordinates
  kPackedWeight,     // sparse conv: packed weight panels
  kGradPartial,      // sparse conv backward: per-chunk weight-gradient partials
  kBlockAccum,       // sparse conv bf16 forward: fp32 accumulators of one block of outputs
  kDenseRows,        // dense_linear bf16: one block of input rows gathered as fp32
  kDenseRowsBf16,    // dense_linear bf16: the same rows rounded to bf16
  kCount
};

// A buffer of at least `bytes` bytes, 64-byte aligned, owned by the calling thread and valid
// until its next request of the same slot. Contents are unspecified.
void* scratch_bytes(ScratchSlot slot, size_t bytes);

template <typename T>
T* scratch(ScratchSlot slot, size_t count) {
  return static_cast<T*>(scratch_bytes(slot, count * sizeof(T)));
}

}  // namespace limoe::ops::detail

// Grow-only per-thread scratch buffers (see scratch.h).
#include "ops/cpu/scratch.h"

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <new>

namespace limoe::ops::detail {
namespace {

struct FreeDeleter {
  void operator()(void* p) const { std::free(p); }
};

struct Buffer {
  std::unique_ptr<void, FreeDeleter> data;
  size_t bytes = 0;
};

}  // namespace

void* scratch_bytes(ScratchSlot slot, size_t bytes) {
  thread_local Buffer buffers[static_cast<int>(ScratchSlot::kCount)];
  Buffer& b = buffers[static_cast<int>(slot)];
  if (b.bytes < bytes || !b.data) {
    // Grow by at least 1/4 so a slowly growing size does not reallocate every call.
    size_t want = std::max(bytes, b.bytes + b.bytes / 4);
    want = (std::max<size_t>(want, 64) + 63) / 64 * 64;
    void* p = std::aligned_alloc(64, want);
    if (!p) throw std::bad_alloc();
    b.data.reset(p);
    b.bytes = want;
  }
  return b.data.get();
}

}  // namespace limoe::ops::detail

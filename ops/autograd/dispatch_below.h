// Helpers for the Autograd kernels: typed handles of our own ops, for redispatching below the
// Autograd key. Not for: public callers (use ops/<op>.h).
#pragma once

#include <ATen/core/dispatch/Dispatcher.h>

namespace limoe::ops::detail {

template <typename Signature>
c10::TypedOperatorHandle<Signature> typed_op(const char* name) {
  return c10::Dispatcher::singleton().findSchemaOrThrow(name, "").typed<Signature>();
}

}  // namespace limoe::ops::detail

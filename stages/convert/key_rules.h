// Naming and layout rules between our module state and an upstream checkpoint: ordered regex
// rules that rename one of our keys to upstream's, and the tensor layout each key needs.
// Not for: reading or writing files (limoe/io/pth/) or choosing a format (upstream_format.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <regex>
#include <string>
#include <vector>

namespace limoe::stages::convert {

// How a tensor is stored upstream compared with ours.
enum class Layout {
  kSame,
  // A sparse-conv kernel in torchsparse v1.4's layout (docs/interop.md): K = 3 as [27, Cin, Cout]
  // with offset index (dz+1)*9 + (dy+1)*3 + (dx+1) (x fastest; ours is z fastest), K = 2 as
  // [8, Cin, Cout] in our order, K = 1 as [Cin, Cout] (ours [1, Cin, Cout]).
  kTorchsparseKernel,
};

struct KeyRule {
  std::regex ours;        // matched against the whole key of our model state
  std::string upstream;   // std::regex_replace format ($1, $2 ...)
  Layout layout = Layout::kSame;
  std::string pattern;    // the regex text, for messages
};

KeyRule rule(const std::string& ours_regex, const std::string& upstream_format, Layout layout = Layout::kSame);

struct MappedKey {
  std::string upstream;  // "" when no rule matches
  Layout layout = Layout::kSame;
};

// The first rule whose regex matches all of `ours`.
MappedKey map_key(const std::vector<KeyRule>& rules, const std::string& ours);

// Upstream tensor -> our layout (`ours_shape` is what our module holds) and back. Throw
// std::runtime_error naming `key` and both shapes when the tensor cannot take that layout.
at::Tensor to_ours(const at::Tensor& upstream, Layout layout, at::IntArrayRef ours_shape, const std::string& key);
at::Tensor to_upstream(const at::Tensor& ours, Layout layout, const std::string& key);

// The index permutation of a 3x3x3 kernel between z-fastest (ours) and x-fastest (torchsparse)
// offset order; it swaps dx and dz, so it is its own inverse.
std::vector<int64_t> swap_xz_offsets_3x3x3();

std::string shape_text(at::IntArrayRef shape);

}  // namespace limoe::stages::convert

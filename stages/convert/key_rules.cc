// Regex renaming and the torchsparse kernel layout (see key_rules.h).
#include "stages/convert/key_rules.h"

#include <ATen/ATen.h>

#include <sstream>
#include <stdexcept>

namespace limoe::stages::convert {

KeyRule rule(const std::string& ours_regex, const std::string& upstream_format, Layout layout) {
  return KeyRule{std::regex(ours_regex), upstream_format, layout, ours_regex};
}

MappedKey map_key(const std::vector<KeyRule>& rules, const std::string& ours) {
  for (const auto& r : rules) {
    std::smatch m;
    if (std::regex_match(ours, m, r.ours)) return {m.format(r.upstream), r.layout};
  }
  return {};
}

std::string shape_text(at::IntArrayRef shape) {
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < shape.size(); ++i) os << (i ? ", " : "") << shape[i];
  os << "]";
  return os.str();
}

std::vector<int64_t> swap_xz_offsets_3x3x3() {
  std::vector<int64_t> perm(27);
  for (int64_t dx = 0; dx < 3; ++dx)
    for (int64_t dy = 0; dy < 3; ++dy)
      for (int64_t dz = 0; dz < 3; ++dz) perm[(dx * 3 + dy) * 3 + dz] = (dz * 3 + dy) * 3 + dx;
  return perm;
}

namespace {

at::Tensor permute_offsets(const at::Tensor& t) {
  const auto perm = swap_xz_offsets_3x3x3();
  return t.index_select(0, at::tensor(perm, at::kLong)).contiguous();
}

}  // namespace

at::Tensor to_ours(const at::Tensor& upstream, Layout layout, at::IntArrayRef ours_shape, const std::string& key) {
  auto mismatch = [&] {
    return std::runtime_error(key + ": upstream shape " + shape_text(upstream.sizes()) + " does not fit our " +
                              shape_text(ours_shape));
  };
  if (layout == Layout::kSame) {
    if (upstream.sizes() != ours_shape) throw mismatch();
    return upstream.contiguous();
  }
  // Torchsparse kernel: ours is [K^3, Cin, Cout].
  if (ours_shape.size() != 3) throw mismatch();
  const int64_t k3 = ours_shape[0];
  if (k3 == 1) {
    if (upstream.dim() != 2 || upstream.size(0) != ours_shape[1] || upstream.size(1) != ours_shape[2]) throw mismatch();
    return upstream.unsqueeze(0).contiguous();
  }
  if (upstream.sizes() != ours_shape) throw mismatch();
  if (k3 == 27) return permute_offsets(upstream);
  if (k3 == 8) return upstream.contiguous();
  throw std::runtime_error(key + ": a " + std::to_string(k3) + "-offset kernel has no torchsparse layout rule");
}

at::Tensor to_upstream(const at::Tensor& ours, Layout layout, const std::string& key) {
  if (layout == Layout::kSame) return ours.contiguous();
  if (ours.dim() != 3)
    throw std::runtime_error(key + ": expected a [K^3, Cin, Cout] kernel, got " + shape_text(ours.sizes()));
  const int64_t k3 = ours.size(0);
  if (k3 == 1) return ours.squeeze(0).contiguous();
  if (k3 == 27) return permute_offsets(ours);
  if (k3 == 8) return ours.contiguous();
  throw std::runtime_error(key + ": a " + std::to_string(k3) + "-offset kernel has no torchsparse layout rule");
}

}  // namespace limoe::stages::convert

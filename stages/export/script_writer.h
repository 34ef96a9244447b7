// Writes TorchScript source for an exported model: fresh local names, indented lines, weights
// copied into the module as parameters/buffers, and define() with a resolver that sees
// torch.ops.limoe (docs/toolchain.md section 2). Not for: what a particular net computes
// (stages/export/script_nets.h) or saving files (stages/export/export_model.h).
#pragma once

#include <torch/csrc/jit/api/module.h>
#include <torch/csrc/jit/frontend/resolver.h>

#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace limoe::stages {

// The resolver for Module::define(): `torch` is the aten builtins plus `torch.ops.<ns>`, and
// `ops.<ns>` (the spelling the serializer writes back) resolves the same way, and `RuntimeError`
// is the exception class (raise).
std::shared_ptr<torch::jit::Resolver> make_ops_resolver();

// A float as a TorchScript literal that parses back to the same double ("1.0", "0.1", "1e-05").
std::string script_float(double v);

class ScriptWriter {
 public:
  explicit ScriptWriter(torch::jit::Module& module) : module_(module) {}

  // Registers a detached copy of `t` on the module under `dotted_name` (dots become "_"; the
  // native module path keeps the weights traceable) and returns "self.<name>". An undefined
  // tensor gives "None" (absent bias). Buffers are running statistics and constants.
  std::string weight(const at::Tensor& t, const std::string& dotted_name);
  std::string buffer(const at::Tensor& t, const std::string& dotted_name);

  // A fresh local variable name "<hint>_<n>".
  std::string fresh(const std::string& hint);
  // `lhs = rhs` with a fresh lhs; returns lhs.
  std::string assign(const std::string& hint, const std::string& rhs);
  void line(const std::string& code);
  void indent() { ++depth_; }
  void dedent() { --depth_; }

  // The body written so far (each line indented by 4 spaces per level plus `base_indent`).
  std::string body(int base_indent = 1) const;

  // A model with bf16 layers (backbones/precision.h): each layer's input is cast to its
  // weight's dtype and the float32-only ops get float32 inputs (stages/export/script_nets.cc).
  void set_mixed_precision(bool on) { mixed_precision_ = on; }
  bool mixed_precision() const { return mixed_precision_; }

  torch::jit::Module& module() { return module_; }

 private:
  std::string register_tensor(const at::Tensor& t, const std::string& dotted_name, bool is_buffer);

  torch::jit::Module& module_;
  std::vector<std::pair<int, std::string>> lines_;
  std::set<std::string> names_;
  std::map<std::string, int64_t> counters_;
  int depth_ = 0;
  bool mixed_precision_ = false;
};

}  // namespace limoe::stages

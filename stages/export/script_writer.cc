// ScriptWriter and the torch.ops-aware resolver.
#include "stages/export/script_writer.h"

#include <torch/csrc/jit/frontend/resolver.h>
#include <torch/csrc/jit/frontend/sugared_value.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace limoe::stages {
namespace {

namespace tj = torch::jit;

// `torch.ops` / `ops`: attribute access gives the builtin namespace of that library.
struct OpsNamespaces : tj::SugaredValue {
  std::string kind() const override { return "torch.ops"; }
  std::shared_ptr<tj::SugaredValue> attr(const tj::SourceRange&, tj::GraphFunction&,
                                         const std::string& ns) override {
    return std::make_shared<tj::BuiltinModule>(ns);
  }
};

// `torch`: the aten builtins, plus `torch.ops`.
struct TorchWithOps : tj::BuiltinModule {
  TorchWithOps() : tj::BuiltinModule("aten") {}
  std::shared_ptr<tj::SugaredValue> attr(const tj::SourceRange& loc, tj::GraphFunction& m,
                                         const std::string& field) override {
    if (field == "ops") return std::make_shared<OpsNamespaces>();
    return tj::BuiltinModule::attr(loc, m, field);
  }
};

struct OpsResolver : tj::Resolver {
  std::shared_ptr<tj::SugaredValue> resolveValue(const std::string& name, tj::GraphFunction& m,
                                                 const tj::SourceRange& loc) override {
    if (name == "torch") return std::make_shared<TorchWithOps>();
    if (name == "ops") return std::make_shared<OpsNamespaces>();
    // C++ define() knows no Python builtins; `raise RuntimeError("...")` needs the exception class.
    if (name == "RuntimeError") return std::make_shared<tj::ExceptionValue>("RuntimeError");
    return tj::nativeResolver()->resolveValue(name, m, loc);
  }
  c10::TypePtr resolveType(const std::string& name, const tj::SourceRange& loc) override {
    return tj::nativeResolver()->resolveType(name, loc);
  }
};

std::string sanitize(const std::string& dotted) {
  std::string s;
  for (char c : dotted) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '_') ? c : '_';
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) s = "w_" + s;
  return s;
}

}  // namespace

std::shared_ptr<torch::jit::Resolver> make_ops_resolver() { return std::make_shared<OpsResolver>(); }

std::string script_float(double v) {
  if (!std::isfinite(v)) throw std::runtime_error("export: non-finite constant in a model setting");
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  std::string s = buf;
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

std::string ScriptWriter::register_tensor(const at::Tensor& t, const std::string& dotted,
                                          bool is_buffer) {
  if (!t.defined()) return "None";
  const std::string name = sanitize(dotted);
  if (!names_.insert(name).second)
    throw std::runtime_error("export: two tensors map to the module attribute \"" + name +
                             "\" (from \"" + dotted + "\")");
  module_.register_parameter(name, t.detach().clone().contiguous(), is_buffer);
  return "self." + name;
}

std::string ScriptWriter::weight(const at::Tensor& t, const std::string& dotted) {
  return register_tensor(t, dotted, false);
}

std::string ScriptWriter::buffer(const at::Tensor& t, const std::string& dotted) {
  return register_tensor(t, dotted, true);
}

std::string ScriptWriter::fresh(const std::string& hint) {
  return hint + "_" + std::to_string(counters_[hint]++);
}

std::string ScriptWriter::assign(const std::string& hint, const std::string& rhs) {
  std::string v = fresh(hint);
  line(v + " = " + rhs);
  return v;
}

void ScriptWriter::line(const std::string& code) { lines_.emplace_back(depth_, code); }

std::string ScriptWriter::body(int base_indent) const {
  std::string out;
  for (const auto& [d, code] : lines_) {
    out += std::string(static_cast<size_t>(4 * (base_indent + d)), ' ');
    out += code;
    out += '\n';
  }
  return out;
}

}  // namespace limoe::stages

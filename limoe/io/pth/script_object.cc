// ScriptObject: attribute lookup in a TorchScript object's BUILD state, with kind checks.
#include "limoe/io/pth/script_object.h"

namespace limoe::io::pth {

ScriptObject::ScriptObject(PickleValue value, std::string path) : value_(std::move(value)), path_(std::move(path)) {
  const std::string where = path_.empty() ? "the archive's root" : path_;
  if (value_.kind() != PickleKind::kObject)
    throw ScriptFieldError(path_, "expected a TorchScript object, got " + value_.describe());
  const PickleValue& state = value_.as_object().state;
  if (!state.is_dict())
    throw ScriptFieldError(path_, "the attributes of " + where + " are " + state.describe() + ", not a dict");
  for (const auto& [k, v] : state.entries())
    if (!k.is_string()) throw ScriptFieldError(path_, "an attribute name of " + where + " is " + k.describe());
}

const std::vector<std::pair<PickleValue, PickleValue>>& ScriptObject::attributes() const {
  return value_.as_object().state.entries();
}

const PickleValue* ScriptObject::find(const std::string& name) const { return value_.as_object().state.find(name); }

const PickleValue& ScriptObject::get(const std::string& name) const {
  const PickleValue* v = find(name);
  if (!v) fail(name, "missing");
  return *v;
}

const PickleValue& ScriptObject::expect(const std::string& name, PickleKind kind, const char* wanted) const {
  const PickleValue& v = get(name);
  if (v.kind() != kind) fail(name, std::string("expected ") + wanted + ", got " + v.describe());
  return v;
}

int64_t ScriptObject::integer(const std::string& name) const {
  return expect(name, PickleKind::kInt, "an int").as_int();
}

double ScriptObject::real(const std::string& name) const {
  return expect(name, PickleKind::kFloat, "a float").as_double();
}

bool ScriptObject::boolean(const std::string& name) const {
  return expect(name, PickleKind::kBool, "a bool").as_bool();
}

const std::string& ScriptObject::text(const std::string& name) const {
  return expect(name, PickleKind::kString, "a str").as_string();
}

const at::Tensor& ScriptObject::tensor(const std::string& name) const {
  return expect(name, PickleKind::kTensor, "a tensor").as_tensor();
}

ScriptObject ScriptObject::object(const std::string& name) const { return ScriptObject(get(name), path_of(name)); }

}  // namespace limoe::io::pth

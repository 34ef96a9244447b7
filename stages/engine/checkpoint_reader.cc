// read_checkpoint_payload / read_module_archive: our archives' values as plain C++ data, every
// field's kind, dtype and shape checked before it is used.
#include "stages/engine/checkpoint_reader.h"

#include <cstring>
#include <stdexcept>

#include "limoe/io/pth/script_object.h"
#include "limoe/io/pth/torch_archive_check.h"

namespace limoe::stages {
namespace {

using io::pth::PickleKind;
using io::pth::PickleValue;
using io::pth::ScriptObject;

// A JSON object written as text by save_checkpoint (scheduler, extra).
nlohmann::json json_object_field(const ScriptObject& root, const std::string& name) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(root.text(name));
  } catch (const nlohmann::json::parse_error& e) {
    root.fail(name, "not valid JSON (at byte " + std::to_string(e.byte) + ")");
  }
  if (!j.is_object()) root.fail(name, std::string("expected a JSON object, got ") + j.type_name());
  return j;
}

// A tensor field of one dtype and, when `numel` >= 0, that many elements.
const torch::Tensor& typed_tensor(const ScriptObject& root, const std::string& name, torch::ScalarType dtype,
                                  int64_t numel) {
  const torch::Tensor& t = root.tensor(name);
  if (t.scalar_type() != dtype || (numel >= 0 && t.numel() != numel) || (numel < 0 && t.dim() != 1))
    root.fail(name, "expected " + (numel >= 0 ? std::to_string(numel) + " " : std::string("a 1-D tensor of ")) +
                        c10::toString(dtype) + " values, got " + root.get(name).describe());
  return t;
}

void flatten_module_tensors(const ScriptObject& module, const std::string& prefix, StateDict& out) {
  for (const auto& [key, value] : module.attributes()) {
    const std::string& name = key.as_string();
    if (value.is_tensor()) {
      out.emplace_back(prefix + name, value.as_tensor());
    } else if (value.kind() == PickleKind::kObject) {
      flatten_module_tensors(module.object(name), prefix + name + ".", out);
    }
    // Other attributes (the "training" flag) carry no weights.
  }
}

// The archive's root object; torch_archive_check's own messages for a broken archive.
PickleValue archive_root(const char* data, size_t size, const std::string& path) {
  return io::pth::read_torch_archive(data, size, path).data;
}

}  // namespace

Checkpoint read_checkpoint_payload(const char* payload, size_t size, const std::string& path, int64_t format) {
  const PickleValue root_value = archive_root(payload, size, path);
  Checkpoint c;
  try {
    const ScriptObject root(root_value, "");
    if (root.integer("format") != format)
      root.fail("format", "version " + std::to_string(root.integer("format")) + ", this build reads " +
                              std::to_string(format));
    c.step = root.integer("step");
    if (c.step < 0) root.fail("step", "negative (" + std::to_string(c.step) + ")");
    c.epoch = root.integer("epoch");
    if (c.epoch < 0) root.fail("epoch", "negative (" + std::to_string(c.epoch) + ")");
    c.config = root.text("config");
    const PickleValue& model = root.get("model");
    if (!model.is_dict()) root.fail("model", "expected a dict of tensors, got " + model.describe());
    for (const auto& [k, v] : model.entries()) {
      if (!k.is_string()) root.fail("model", "a key is " + k.describe());
      if (!v.is_tensor()) root.fail("model", "entry '" + k.as_string() + "' is " + v.describe() + ", not a tensor");
      c.model.emplace_back(k.as_string(), v.as_tensor());
    }
    const torch::Tensor& opt = typed_tensor(root, "optimizer", torch::kUInt8, -1);
    c.optimizer.assign(reinterpret_cast<const char*>(opt.contiguous().data_ptr<uint8_t>()),
                       static_cast<size_t>(opt.numel()));
    c.scheduler = json_object_field(root, "scheduler");
    c.extra = json_object_field(root, "extra");
    const PickleValue& rngs = root.get("torch_rng");
    if (rngs.kind() != PickleKind::kList) root.fail("torch_rng", "expected a list of tensors, got " + rngs.describe());
    for (const auto& r : rngs.items()) {
      if (!r.is_tensor() || r.as_tensor().scalar_type() != torch::kUInt8 || r.as_tensor().dim() != 1)
        root.fail("torch_rng", "expected 1-D uint8 generator states, got " + r.describe());
      c.torch_rng.push_back(r.as_tensor());
    }
    const torch::Tensor rng = typed_tensor(root, "rng_state", torch::kInt64, 4).contiguous();
    std::memcpy(c.rng_state.data(), rng.data_ptr<int64_t>(), sizeof(c.rng_state));
    const int64_t seed_bits = root.integer("data_seed");  // the uint64 seed's bits, as the writer stores them
    std::memcpy(&c.data_seed, &seed_bits, 8);
  } catch (const io::pth::ScriptFieldError& e) {
    throw std::runtime_error(path + ": unreadable checkpoint " +
                             (e.field().empty() ? std::string("archive") : "field \"" + e.field() + "\"") + ": " +
                             e.what());
  }
  return c;
}

StateDict read_module_archive(const char* data, size_t size, const std::string& path) {
  const PickleValue root = archive_root(data, size, path);
  StateDict out;
  try {
    flatten_module_tensors(ScriptObject(root, ""), "", out);
  } catch (const io::pth::ScriptFieldError& e) {
    throw std::runtime_error(path + ": not a torch::save module archive" +
                             (e.field().empty() ? std::string() : " (attribute \"" + e.field() + "\")") + ": " +
                             e.what());
  }
  return out;
}

}  // namespace limoe::stages

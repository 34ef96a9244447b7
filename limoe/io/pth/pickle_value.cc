// PickleValue: constructors, checked accessors, dict semantics and descriptions.
#include "limoe/io/pth/pickle_value.h"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace limoe::io::pth {

const char* kind_name(PickleKind kind) {
  switch (kind) {
    case PickleKind::kNone: return "None";
    case PickleKind::kBool: return "bool";
    case PickleKind::kInt: return "int";
    case PickleKind::kBigInt: return "int (>64 bit)";
    case PickleKind::kFloat: return "float";
    case PickleKind::kString: return "str";
    case PickleKind::kBytes: return "bytes";
    case PickleKind::kList: return "list";
    case PickleKind::kTuple: return "tuple";
    case PickleKind::kSet: return "set";
    case PickleKind::kDict: return "dict";
    case PickleKind::kTensor: return "tensor";
    case PickleKind::kGlobal: return "global";
    case PickleKind::kObject: return "object";
  }
  return "?";
}

namespace {

std::shared_ptr<PickleNode> make(PickleKind k) {
  auto n = std::make_shared<PickleNode>();
  n->kind = k;
  return n;
}

// A node of kind `k` whose one payload member `field` is `value` (most kinds carry just one).
template <class T, class V>
std::shared_ptr<PickleNode> make_pickle_with(PickleKind k, T PickleNode::*field, V&& value) {
  auto n = make(k);
  (*n).*field = std::forward<V>(value);
  return n;
}

// The node of a global or object: a dotted name.
std::shared_ptr<PickleNode> make_pickle_named(PickleKind k, std::string module, std::string name) {
  auto n = make(k);
  n->object = std::make_unique<PickleObject>();
  n->object->module = std::move(module);
  n->object->name = std::move(name);
  return n;
}

[[noreturn]] void wrong_kind(const char* want, const PickleValue& v) {
  throw std::runtime_error(std::string("expected ") + want + ", got " + v.describe());
}

const PickleValue& none_value() {
  static const PickleValue v;
  return v;
}

}  // namespace

void PickleNode::clear_children() {
  items.clear();
  entries.clear();
  key_index.clear();
  attributes.reset();
  if (object) {
    object->args = PickleValue();
    object->kwargs = PickleValue();
    object->state = PickleValue();
    object->list_items.clear();
    object->dict_items.clear();
  }
}

PickleValue::PickleValue() : node_(make(PickleKind::kNone)) {}
PickleValue::PickleValue(std::shared_ptr<PickleNode> n) : node_(std::move(n)) {}

PickleValue PickleValue::none() { return PickleValue(); }
PickleValue PickleValue::boolean(bool v) {
  auto n = make(PickleKind::kBool);
  n->flag = v;
  n->i = v ? 1 : 0;
  return PickleValue(n);
}
PickleValue PickleValue::integer(int64_t v) {
  return PickleValue(make_pickle_with(PickleKind::kInt, &PickleNode::i, v));
}
PickleValue PickleValue::big_integer(std::string little_endian_bytes) {
  return PickleValue(make_pickle_with(PickleKind::kBigInt, &PickleNode::s, std::move(little_endian_bytes)));
}
PickleValue PickleValue::real(double v) {
  return PickleValue(make_pickle_with(PickleKind::kFloat, &PickleNode::f, v));
}
PickleValue PickleValue::string(std::string v) {
  return PickleValue(make_pickle_with(PickleKind::kString, &PickleNode::s, std::move(v)));
}
PickleValue PickleValue::bytes(std::string v) {
  return PickleValue(make_pickle_with(PickleKind::kBytes, &PickleNode::s, std::move(v)));
}
PickleValue PickleValue::list(std::vector<PickleValue> items) {
  return PickleValue(make_pickle_with(PickleKind::kList, &PickleNode::items, std::move(items)));
}
PickleValue PickleValue::tuple(std::vector<PickleValue> items) {
  return PickleValue(make_pickle_with(PickleKind::kTuple, &PickleNode::items, std::move(items)));
}
PickleValue PickleValue::set(std::vector<PickleValue> items, bool frozen) {
  auto n = make_pickle_with(PickleKind::kSet, &PickleNode::items, std::move(items));
  n->flag = frozen;
  return PickleValue(n);
}
PickleValue PickleValue::dict(bool ordered) {
  return PickleValue(make_pickle_with(PickleKind::kDict, &PickleNode::flag, ordered));
}
PickleValue PickleValue::tensor(at::Tensor t) {
  return PickleValue(make_pickle_with(PickleKind::kTensor, &PickleNode::tensor, std::move(t)));
}
PickleValue PickleValue::global(std::string module, std::string name) {
  return PickleValue(make_pickle_named(PickleKind::kGlobal, std::move(module), std::move(name)));
}
PickleValue PickleValue::object(std::string module, std::string name, ObjectCtor ctor, PickleValue args) {
  auto n = make_pickle_named(PickleKind::kObject, std::move(module), std::move(name));
  n->object->ctor = ctor;
  n->object->args = std::move(args);
  return PickleValue(n);
}

PickleKind PickleValue::kind() const { return node_->kind; }

bool PickleValue::is_sequence() const {
  const auto k = kind();
  return k == PickleKind::kList || k == PickleKind::kTuple || k == PickleKind::kSet;
}

bool PickleValue::as_bool() const {
  if (kind() != PickleKind::kBool) wrong_kind("bool", *this);
  return node_->flag;
}
int64_t PickleValue::as_int() const {
  if (kind() != PickleKind::kInt && kind() != PickleKind::kBool) wrong_kind("int", *this);
  return node_->i;
}
double PickleValue::as_double() const {
  if (kind() == PickleKind::kFloat) return node_->f;
  if (kind() == PickleKind::kInt || kind() == PickleKind::kBool) return static_cast<double>(node_->i);
  wrong_kind("float", *this);
}
const std::string& PickleValue::as_string() const {
  if (kind() != PickleKind::kString) wrong_kind("str", *this);
  return node_->s;
}
const std::string& PickleValue::as_bytes() const {
  if (kind() != PickleKind::kBytes && kind() != PickleKind::kBigInt) wrong_kind("bytes", *this);
  return node_->s;
}
const at::Tensor& PickleValue::as_tensor() const {
  if (kind() != PickleKind::kTensor) wrong_kind("tensor", *this);
  return node_->tensor;
}
const std::vector<PickleValue>& PickleValue::items() const {
  if (!is_sequence()) wrong_kind("list, tuple or set", *this);
  return node_->items;
}
const std::vector<std::pair<PickleValue, PickleValue>>& PickleValue::entries() const {
  if (kind() != PickleKind::kDict) wrong_kind("dict", *this);
  return node_->entries;
}
const PickleObject& PickleValue::as_object() const {
  if (kind() != PickleKind::kObject) wrong_kind("object", *this);
  return *node_->object;
}
PickleObject& PickleValue::mutable_object() {
  if (kind() != PickleKind::kObject) wrong_kind("object", *this);
  return *node_->object;
}
const std::string& PickleValue::module() const {
  static const std::string empty;
  return node_->object ? node_->object->module : empty;
}
const std::string& PickleValue::name() const {
  static const std::string empty;
  return node_->object ? node_->object->name : empty;
}
std::string PickleValue::qualified_name() const {
  if (!node_->object) return "";
  return module() + "." + name();
}
bool PickleValue::ordered() const { return kind() == PickleKind::kDict && node_->flag; }
bool PickleValue::frozen() const { return kind() == PickleKind::kSet && node_->flag; }
const PickleValue& PickleValue::dict_attributes() const {
  return node_->attributes ? *node_->attributes : none_value();
}

const PickleValue* PickleValue::find(const std::string& key) const {
  if (kind() != PickleKind::kDict) return nullptr;
  if (key.size() + 1 > kMaxHashedKeyBytes) {  // long keys are not indexed
    for (const auto& [k, v] : node_->entries)
      if (k.kind() == PickleKind::kString && k.node_->s == key) return &v;
    return nullptr;
  }
  auto it = node_->key_index.find("s" + key);
  return it == node_->key_index.end() ? nullptr : &node_->entries[it->second].second;
}

void PickleValue::append(PickleValue v) {
  switch (kind()) {
    case PickleKind::kList:
    case PickleKind::kSet: node_->items.push_back(std::move(v)); return;
    case PickleKind::kObject: node_->object->list_items.push_back(std::move(v)); return;
    default: throw std::runtime_error("cannot append to " + describe());
  }
}

void PickleValue::set_item(PickleValue key, PickleValue v) {
  if (kind() == PickleKind::kObject) {
    node_->object->dict_items.emplace_back(std::move(key), std::move(v));
    return;
  }
  if (kind() != PickleKind::kDict) throw std::runtime_error("cannot set an item of " + describe());
  // Python semantics: an equal key keeps its place and takes the new value.
  std::string h = hash_key(key);
  if (!h.empty()) {
    auto [it, inserted] = node_->key_index.emplace(std::move(h), node_->entries.size());
    if (!inserted) {
      node_->entries[it->second].second = std::move(v);
      return;
    }
  }
  node_->entries.emplace_back(std::move(key), std::move(v));
}

void PickleValue::set_dict_attributes(PickleValue state) {
  if (kind() != PickleKind::kDict) throw std::runtime_error("cannot set attributes of " + describe());
  node_->attributes = std::make_unique<PickleValue>(std::move(state));
}

std::string hash_key(const PickleValue& v, int depth) {
  std::string h = hash_key_unbounded(v, depth);
  // Keys longer than this are treated as unhashable (kept, never merged): hashing them on every
  // SETITEM would let a small hostile pickle (one long key fetched from the memo a million times)
  // cost minutes. Checkpoint keys are far shorter.
  return h.size() > kMaxHashedKeyBytes ? std::string() : h;
}

std::string hash_key_unbounded(const PickleValue& v, int depth) {
  if (depth > 8) return "";
  const PickleNode* n = v.node();
  if (n->s.size() > kMaxHashedKeyBytes) return "";
  switch (n->kind) {
    case PickleKind::kNone: return "N";
    case PickleKind::kBool:
    case PickleKind::kInt: return "i" + std::to_string(n->i);
    case PickleKind::kFloat: {
      if (std::isfinite(n->f) && n->f == std::floor(n->f) && std::fabs(n->f) < 9e18)
        return "i" + std::to_string(static_cast<int64_t>(n->f));
      char buf[40];
      std::snprintf(buf, sizeof buf, "f%.17g", n->f);
      return buf;
    }
    case PickleKind::kBigInt: return "I" + n->s;
    case PickleKind::kString: return "s" + n->s;
    case PickleKind::kBytes: return "b" + n->s;
    case PickleKind::kTuple: {
      std::string out = "(";
      for (const auto& e : n->items) {
        std::string h = hash_key_unbounded(e, depth + 1);
        if (h.empty()) return "";
        out += std::to_string(h.size()) + ":" + h;
        if (out.size() > kMaxHashedKeyBytes) return "";
      }
      return out + ")";
    }
    case PickleKind::kGlobal: return "g" + v.qualified_name();
    default: return "";
  }
}

std::string PickleValue::describe() const {
  std::ostringstream os;
  switch (kind()) {
    case PickleKind::kNone: return "None";
    case PickleKind::kBool: return node_->flag ? "True" : "False";
    case PickleKind::kInt: return "int " + std::to_string(node_->i);
    case PickleKind::kBigInt: return "int (" + std::to_string(node_->s.size()) + " bytes)";
    case PickleKind::kFloat: os << "float " << node_->f; return os.str();
    case PickleKind::kString: {
      // Short and on one line: control characters become '?'.
      std::string t = node_->s.size() > 40 ? node_->s.substr(0, 40) + "..." : node_->s;
      for (auto& c : t)
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
      return "str '" + t + "'";
    }
    case PickleKind::kBytes: return "bytes(" + std::to_string(node_->s.size()) + ")";
    case PickleKind::kList: return "list(" + std::to_string(node_->items.size()) + ")";
    case PickleKind::kTuple: return "tuple(" + std::to_string(node_->items.size()) + ")";
    case PickleKind::kSet:
      return std::string(node_->flag ? "frozenset(" : "set(") + std::to_string(node_->items.size()) + ")";
    case PickleKind::kDict:
      return std::string(node_->flag ? "OrderedDict(" : "dict(") + std::to_string(node_->entries.size()) + ")";
    case PickleKind::kTensor: {
      os << "tensor " << node_->tensor.scalar_type() << " [";
      for (int64_t d = 0; d < node_->tensor.dim(); ++d) os << (d ? ", " : "") << node_->tensor.size(d);
      os << "]";
      return os.str();
    }
    case PickleKind::kGlobal: return "global " + qualified_name();
    case PickleKind::kObject: return "object " + qualified_name();
  }
  return "?";
}

}  // namespace limoe::io::pth

// The value tree a PyTorch checkpoint's pickle decodes into (dicts, lists, tensors, placeholders).
// Not for: running Python objects: unknown classes stay placeholders that record name, args, state.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace limoe::io::pth {

// Every problem reading or writing a .pth file: the message names the file and the problem.
class PthError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class PickleKind {
  kNone,
  kBool,
  kInt,       // fits int64
  kBigInt,    // wider than 64 bits: little-endian two's complement bytes in as_bytes()
  kFloat,
  kString,    // UTF-8 text (Python str)
  kBytes,     // raw bytes (Python bytes)
  kList,
  kTuple,
  kSet,       // set or frozenset (frozen() says which); elements in file order
  kDict,      // dict or collections.OrderedDict (ordered() says which); entries in file order
  kTensor,    // torch._utils._rebuild_tensor_v2 / _rebuild_parameter: a CPU at::Tensor
  kGlobal,    // a bare reference to module.name (e.g. torch.float32, a class)
  kObject,    // an instance of any other global: name + constructor args + BUILD state
};

const char* kind_name(PickleKind kind);

// How a placeholder object was made: REDUCE (callable(*args)), NEWOBJ (cls.__new__(cls, *args)),
// NEWOBJ_EX (with kwargs) or INST/OBJ (protocol 0/1).
enum class ObjectCtor { kReduce, kNewObj, kNewObjEx, kInst };

struct PickleObject;
struct PickleNode;

// A value with reference semantics like Python's: copies share the node, and containers reached
// twice in a file (the memo) are the same node. Values read by read_pth() are acyclic and at most
// `max_depth` deep; a walker over a shared structure should memoise on node() to stay linear.
class PickleValue {
 public:
  PickleValue();  // None

  static PickleValue none();
  static PickleValue boolean(bool v);
  static PickleValue integer(int64_t v);
  static PickleValue big_integer(std::string little_endian_bytes);
  static PickleValue real(double v);
  static PickleValue string(std::string v);
  static PickleValue bytes(std::string v);
  static PickleValue list(std::vector<PickleValue> items = {});
  static PickleValue tuple(std::vector<PickleValue> items = {});
  static PickleValue set(std::vector<PickleValue> items = {}, bool frozen = false);
  static PickleValue dict(bool ordered = false);
  static PickleValue tensor(at::Tensor t);
  static PickleValue global(std::string module, std::string name);
  static PickleValue object(std::string module, std::string name, ObjectCtor ctor, PickleValue args);

  PickleKind kind() const;
  bool is_none() const { return kind() == PickleKind::kNone; }
  bool is_dict() const { return kind() == PickleKind::kDict; }
  bool is_tensor() const { return kind() == PickleKind::kTensor; }
  bool is_string() const { return kind() == PickleKind::kString; }
  bool is_sequence() const;  // list, tuple or set

  // Accessors throw std::runtime_error naming the wanted and the actual kind.
  bool as_bool() const;
  int64_t as_int() const;     // int or bool
  double as_double() const;   // float, int or bool
  const std::string& as_string() const;  // str
  const std::string& as_bytes() const;   // bytes or big-int bytes
  const at::Tensor& as_tensor() const;
  const std::vector<PickleValue>& items() const;  // list, tuple, set
  const std::vector<std::pair<PickleValue, PickleValue>>& entries() const;  // dict
  const PickleObject& as_object() const;
  // Module and name of a global or object ("" otherwise).
  const std::string& module() const;
  const std::string& name() const;
  std::string qualified_name() const;  // "module.name"
  bool ordered() const;  // OrderedDict
  bool frozen() const;   // frozenset
  // State given by BUILD to an OrderedDict (e.g. a state_dict's `_metadata`); None if none.
  const PickleValue& dict_attributes() const;

  // Dict lookup by str key; nullptr when this is not a dict or the key is absent.
  const PickleValue* find(const std::string& key) const;
  // Python-like short description: "dict(3)", "tensor float32 [64, 3]", "object numpy.dtype".
  std::string describe() const;

  // Mutation (used by the unpickler and by callers building a tree to write).
  void append(PickleValue v);                  // list / set / object list items
  void set_item(PickleValue key, PickleValue v);  // dict (replaces an equal key) / object
  void set_dict_attributes(PickleValue state);
  PickleObject& mutable_object();

  const PickleNode* node() const { return node_.get(); }
  std::shared_ptr<PickleNode> shared_node() const { return node_; }

 private:
  explicit PickleValue(std::shared_ptr<PickleNode> n);
  std::shared_ptr<PickleNode> node_;
};

// A placeholder for an instance of a global the reader does not model. Nothing of it is run.
struct PickleObject {
  std::string module;
  std::string name;
  ObjectCtor ctor = ObjectCtor::kReduce;
  PickleValue args;    // tuple given to the constructor
  PickleValue kwargs;  // NEWOBJ_EX only
  PickleValue state;   // BUILD argument (None when not built)
  std::vector<PickleValue> list_items;                       // APPEND(S) into the object
  std::vector<std::pair<PickleValue, PickleValue>> dict_items;  // SETITEM(S) into the object
};

// One node of the tree; PickleValue is a handle to it.
struct PickleNode {
  PickleKind kind = PickleKind::kNone;
  bool flag = false;  // bool value / ordered dict / frozen set
  int64_t i = 0;
  double f = 0;
  std::string s;      // string, bytes, big-int bytes
  std::vector<PickleValue> items;
  std::vector<std::pair<PickleValue, PickleValue>> entries;
  std::unordered_map<std::string, size_t> key_index;  // hash_key() -> entry, hashable keys only
  std::unique_ptr<PickleValue> attributes;  // OrderedDict BUILD state
  at::Tensor tensor;
  std::unique_ptr<PickleObject> object;     // object; for a global only module/name are used

  // Drops every child handle (breaks cycles; used when a failed read discards its nodes).
  void clear_children();
};

// Text that identifies a hashable key the way Python's == would for the kinds a checkpoint uses
// (str, bytes, int/bool, float, None, tuples of those); "" when the value is not hashable or its
// text would exceed kMaxHashedKeyBytes (such keys are kept as they come, never merged).
constexpr size_t kMaxHashedKeyBytes = 1024;
std::string hash_key(const PickleValue& v, int depth = 0);
std::string hash_key_unbounded(const PickleValue& v, int depth);

}  // namespace limoe::io::pth

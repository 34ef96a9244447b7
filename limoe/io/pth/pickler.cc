// Pickle protocol 2 writer for torch.save-compatible archives.
#include "limoe/io/pth/pickler.h"

#include <cstring>
#include <unordered_map>
#include <unordered_set>

namespace limoe::io::pth {

namespace {

struct DtypeName {
  at::ScalarType dtype;
  const char* name;
};
constexpr DtypeName kStorageNames[] = {
    {at::kFloat, "FloatStorage"},     {at::kDouble, "DoubleStorage"},
    {at::kHalf, "HalfStorage"},       {at::kBFloat16, "BFloat16Storage"},
    {at::kLong, "LongStorage"},       {at::kInt, "IntStorage"},
    {at::kShort, "ShortStorage"},     {at::kChar, "CharStorage"},
    {at::kByte, "ByteStorage"},       {at::kBool, "BoolStorage"},
    {at::kComplexFloat, "ComplexFloatStorage"}, {at::kComplexDouble, "ComplexDoubleStorage"},
};

class Pickler {
 public:
  Pickler(std::vector<StorageRef>& storages, size_t max_depth) : storages_(storages), max_depth_(max_depth) {}

  std::string run(const PickleValue& root) {
    op(0x80);
    op(2);
    save(root, 0);
    op('.');
    return std::move(out_);
  }

 private:
  void op(uint8_t b) { out_ += static_cast<char>(b); }
  void le(uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_ += static_cast<char>((v >> (8 * i)) & 0xFF);
  }
  void global(const std::string& module, const std::string& name) {
    if (module.find('\n') != std::string::npos || name.find('\n') != std::string::npos)
      throw PthError("global name '" + module + "." + name + "' contains a newline");
    op('c');
    out_ += module + "\n" + name + "\n";
  }
  void text(const std::string& s) {
    if (s.size() > 0xFFFFFFFFull) throw PthError("string longer than 4 GiB");
    op('X');
    le(s.size(), 4);
    out_ += s;
  }
  void integer(int64_t v) {
    if (v >= 0 && v < 256) {
      op('K');
      le(static_cast<uint64_t>(v), 1);
    } else if (v >= 0 && v < 65536) {
      op('M');
      le(static_cast<uint64_t>(v), 2);
    } else if (v >= INT32_MIN && v <= INT32_MAX) {
      op('J');
      le(static_cast<uint32_t>(static_cast<int32_t>(v)), 4);
    } else {
      // LONG1: minimal little-endian two's complement.
      std::string bytes;
      uint64_t u = static_cast<uint64_t>(v);
      for (int i = 0; i < 8; ++i) bytes += static_cast<char>((u >> (8 * i)) & 0xFF);
      const char sign = v < 0 ? static_cast<char>(0xFF) : 0;
      while (bytes.size() > 1 && bytes.back() == sign && ((bytes[bytes.size() - 2] & 0x80) != 0) == (v < 0))
        bytes.pop_back();
      op(0x8a);
      le(bytes.size(), 1);
      out_ += bytes;
    }
  }
  void big_integer(const std::string& bytes) {
    if (bytes.size() < 256) {
      op(0x8a);
      le(bytes.size(), 1);
    } else {
      op(0x8b);
      le(bytes.size(), 4);
    }
    out_ += bytes;
  }
  void bytes(const std::string& b) {
    // Protocol 2 has no bytes opcode: Python writes _codecs.encode(<latin-1 text>, 'latin1').
    if (b.empty()) {
      global("builtins", "bytes");
      op(')');
      op('R');
      return;
    }
    global("_codecs", "encode");
    std::string latin;
    latin.reserve(b.size() * 2);
    for (unsigned char c : b) {
      if (c < 0x80) {
        latin += static_cast<char>(c);
      } else {
        latin += static_cast<char>(0xC0 | (c >> 6));
        latin += static_cast<char>(0x80 | (c & 0x3F));
      }
    }
    text(latin);
    text("latin1");
    op(0x86);
    op('R');
  }
  // Memo: a node written before is fetched instead of written again.
  bool fetch_memo(const PickleNode* n) {
    auto it = memo_.find(n);
    if (it == memo_.end()) return false;
    if (it->second < 256) {
      op('h');
      le(it->second, 1);
    } else {
      op('j');
      le(it->second, 4);
    }
    return true;
  }
  void put_memo(const PickleNode* n) {
    const uint32_t i = static_cast<uint32_t>(memo_.size());
    memo_[n] = i;
    if (i < 256) {
      op('q');
      le(i, 1);
    } else {
      op('r');
      le(i, 4);
    }
  }
  void save_items(const std::vector<PickleValue>& items, size_t depth, uint8_t batch_op) {
    for (size_t start = 0; start < items.size(); start += 1000) {
      op('(');
      for (size_t i = start; i < std::min(items.size(), start + 1000); ++i) save(items[i], depth + 1);
      op(batch_op);
    }
  }
  void save_entries(const std::vector<std::pair<PickleValue, PickleValue>>& entries, size_t depth) {
    for (size_t start = 0; start < entries.size(); start += 1000) {
      op('(');
      for (size_t i = start; i < std::min(entries.size(), start + 1000); ++i) {
        save(entries[i].first, depth + 1);
        save(entries[i].second, depth + 1);
      }
      op('u');
    }
  }
  void tensor(const at::Tensor& t) {
    if (!t.defined()) throw PthError("an undefined tensor cannot be written");
    if (!t.device().is_cpu()) throw PthError("only CPU tensors can be written (got " + t.device().str() + ")");
    if (t.layout() != at::kStrided) throw PthError("sparse tensors cannot be written");
    if (t.is_quantized()) throw PthError("quantized tensors cannot be written");
    const c10::Storage& st = t.storage();
    auto [it, fresh] = keys_.emplace(st.unsafeGetStorageImpl(), std::make_pair(std::to_string(keys_.size()), t.scalar_type()));
    if (fresh) {
      storages_.push_back({it->second.first, st});
    } else if (it->second.second != t.scalar_type()) {
      throw PthError("two tensors view the same storage as different dtypes");
    }
    global("torch._utils", "_rebuild_tensor_v2");
    op('(');
    // Persistent id ('storage', torch.XStorage, key, 'cpu', numel).
    op('(');
    text("storage");
    global("torch", storage_class_name(t.scalar_type()));
    text(it->second.first);
    text("cpu");
    integer(static_cast<int64_t>(st.nbytes() / t.element_size()));
    op('t');
    op('Q');
    integer(t.storage_offset());
    op('(');
    for (int64_t s : t.sizes()) integer(s);
    op('t');
    op('(');
    for (int64_t s : t.strides()) integer(s);
    op('t');
    op(0x89);  // requires_grad False: a state dict holds plain data
    global("collections", "OrderedDict");
    op(')');
    op('R');
    op('t');
    op('R');
  }

  void save(const PickleValue& v, size_t depth) {
    if (depth > max_depth_) throw PthError("value nested deeper than " + std::to_string(max_depth_) + " levels");
    const PickleNode* n = v.node();
    switch (n->kind) {
      case PickleKind::kNone: op('N'); return;
      case PickleKind::kBool: op(n->flag ? 0x88 : 0x89); return;
      case PickleKind::kInt: integer(n->i); return;
      case PickleKind::kBigInt: big_integer(n->s); return;
      case PickleKind::kFloat: {
        uint64_t bits;
        std::memcpy(&bits, &n->f, 8);
        op('G');
        for (int i = 7; i >= 0; --i) out_ += static_cast<char>((bits >> (8 * i)) & 0xFF);
        return;
      }
      case PickleKind::kString: text(n->s); return;
      case PickleKind::kBytes: bytes(n->s); return;
      case PickleKind::kGlobal: global(v.module(), v.name()); return;
      default: break;
    }
    // Python's memo could write a list that holds itself; the reader refuses such files, so the
    // writer does too.
    if (open_.count(n)) throw PthError("the value contains itself; recursive structures cannot be written");
    if (fetch_memo(n)) return;
    open_.insert(n);
    switch (n->kind) {
      case PickleKind::kTuple:
        op('(');
        for (const auto& e : n->items) save(e, depth + 1);
        op('t');
        put_memo(n);
        break;
      case PickleKind::kList:
        op(']');
        put_memo(n);
        save_items(n->items, depth, 'e');
        break;
      case PickleKind::kSet:
        global("builtins", n->flag ? "frozenset" : "set");
        op(']');
        save_items(n->items, depth, 'e');
        op(0x85);
        op('R');
        put_memo(n);
        break;
      case PickleKind::kDict:
        if (n->flag) {
          global("collections", "OrderedDict");
          op(')');
          op('R');
        } else {
          op('}');
        }
        put_memo(n);
        save_entries(n->entries, depth);
        if (n->attributes && !n->attributes->is_none()) {
          save(*n->attributes, depth + 1);
          op('b');
        }
        break;
      case PickleKind::kTensor:
        tensor(n->tensor);
        put_memo(n);
        break;
      case PickleKind::kObject: {
        const PickleObject& o = *n->object;
        global(o.module, o.name);
        if (o.ctor == ObjectCtor::kNewObj || o.ctor == ObjectCtor::kNewObjEx) {
          save(o.args.kind() == PickleKind::kTuple ? o.args : PickleValue::tuple(), depth + 1);
          if (o.ctor == ObjectCtor::kNewObjEx) {
            save(o.kwargs.is_dict() ? o.kwargs : PickleValue::dict(), depth + 1);
            op(0x92);
          } else {
            op(0x81);
          }
        } else {
          save(o.args.kind() == PickleKind::kTuple ? o.args : PickleValue::tuple(), depth + 1);
          op('R');
        }
        put_memo(n);
        if (!o.list_items.empty()) save_items(o.list_items, depth, 'e');
        if (!o.dict_items.empty()) save_entries(o.dict_items, depth);
        if (!o.state.is_none()) {
          save(o.state, depth + 1);
          op('b');
        }
        break;
      }
      default: break;
    }
    open_.erase(n);
  }

  std::vector<StorageRef>& storages_;
  size_t max_depth_;
  std::string out_;
  std::unordered_map<const PickleNode*, uint32_t> memo_;
  std::unordered_set<const PickleNode*> open_;
  std::unordered_map<const c10::StorageImpl*, std::pair<std::string, at::ScalarType>> keys_;
};

}  // namespace

std::string storage_class_name(at::ScalarType dtype) {
  for (const auto& d : kStorageNames)
    if (d.dtype == dtype) return d.name;
  throw PthError(std::string("no torch storage type for dtype ") + c10::toString(dtype));
}

bool storage_class_dtype(const std::string& name, at::ScalarType& dtype) {
  for (const auto& d : kStorageNames)
    if (name == d.name) {
      dtype = d.dtype;
      return true;
    }
  return false;
}

std::string pickle_for_torch(const PickleValue& root, std::vector<StorageRef>& storages, size_t max_depth) {
  return Pickler(storages, max_depth).run(root);
}

}  // namespace limoe::io::pth

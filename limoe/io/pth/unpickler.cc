// The pickle VM: a stack machine over the opcodes of protocols 0-5, with a memo, a mark stack and
// a table of the few globals a checkpoint needs as real values. Nothing is executed or imported.
#include "limoe/io/pth/unpickler.h"

#include "limoe/io/pth/pickler.h"

#include <ATen/ops/empty.h>
#include <c10/util/Exception.h>

#include <cstring>
#include <limits>
#include <unordered_map>
#include <unordered_set>

namespace limoe::io::pth {

namespace {

const char* opcode_name(uint8_t op) {
  switch (op) {
    case '(': return "MARK";
    case '.': return "STOP";
    case '0': return "POP";
    case '1': return "POP_MARK";
    case '2': return "DUP";
    case 'F': return "FLOAT";
    case 'I': return "INT";
    case 'J': return "BININT";
    case 'K': return "BININT1";
    case 'L': return "LONG";
    case 'M': return "BININT2";
    case 'N': return "NONE";
    case 'P': return "PERSID";
    case 'Q': return "BINPERSID";
    case 'R': return "REDUCE";
    case 'S': return "STRING";
    case 'T': return "BINSTRING";
    case 'U': return "SHORT_BINSTRING";
    case 'V': return "UNICODE";
    case 'X': return "BINUNICODE";
    case 'a': return "APPEND";
    case 'b': return "BUILD";
    case 'c': return "GLOBAL";
    case 'd': return "DICT";
    case '}': return "EMPTY_DICT";
    case 'e': return "APPENDS";
    case 'g': return "GET";
    case 'h': return "BINGET";
    case 'i': return "INST";
    case 'j': return "LONG_BINGET";
    case 'l': return "LIST";
    case ']': return "EMPTY_LIST";
    case 'o': return "OBJ";
    case 'p': return "PUT";
    case 'q': return "BINPUT";
    case 'r': return "LONG_BINPUT";
    case 's': return "SETITEM";
    case 't': return "TUPLE";
    case ')': return "EMPTY_TUPLE";
    case 'u': return "SETITEMS";
    case 'G': return "BINFLOAT";
    case 0x80: return "PROTO";
    case 0x81: return "NEWOBJ";
    case 0x82: return "EXT1";
    case 0x83: return "EXT2";
    case 0x84: return "EXT4";
    case 0x85: return "TUPLE1";
    case 0x86: return "TUPLE2";
    case 0x87: return "TUPLE3";
    case 0x88: return "NEWTRUE";
    case 0x89: return "NEWFALSE";
    case 0x8a: return "LONG1";
    case 0x8b: return "LONG4";
    case 'B': return "BINBYTES";
    case 'C': return "SHORT_BINBYTES";
    case 0x8c: return "SHORT_BINUNICODE";
    case 0x8d: return "BINUNICODE8";
    case 0x8e: return "BINBYTES8";
    case 0x8f: return "EMPTY_SET";
    case 0x90: return "ADDITEMS";
    case 0x91: return "FROZENSET";
    case 0x92: return "NEWOBJ_EX";
    case 0x93: return "STACK_GLOBAL";
    case 0x94: return "MEMOIZE";
    case 0x95: return "FRAME";
    case 0x96: return "BYTEARRAY8";
    case 0x97: return "NEXT_BUFFER";
    case 0x98: return "READONLY_BUFFER";
    default: return nullptr;
  }
}

// Problems inside the VM; unpickle() adds the offset and opcode.
struct VmError {
  std::string what;
};
[[noreturn]] void fail(std::string what) { throw VmError{std::move(what)}; }

// Appends code point `cp` to `out` as UTF-8.
void put_utf8(std::string& out, uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

// UTF-8 text whose code points are all < 256 -> those code points as bytes (Python's
// str.encode('latin1'), which protocol 2 uses to carry bytes).
std::string utf8_to_latin1(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    const auto c = static_cast<uint8_t>(s[i]);
    if (c < 0x80) {
      out += static_cast<char>(c);
    } else if ((c & 0xE0) == 0xC0 && i + 1 < s.size()) {
      const uint32_t cp = ((c & 0x1Fu) << 6) | (static_cast<uint8_t>(s[i + 1]) & 0x3Fu);
      if (cp > 0xFF) fail("_codecs.encode: character U+" + std::to_string(cp) + " is not latin-1");
      out += static_cast<char>(cp);
      ++i;
    } else {
      fail("_codecs.encode: text is not latin-1");
    }
  }
  return out;
}

int64_t parse_decimal(const std::string& line) {
  std::string t = line;
  if (!t.empty() && (t.back() == 'L')) t.pop_back();  // Python 2 long suffix
  if (t.empty()) fail("empty number");
  size_t i = (t[0] == '-' || t[0] == '+') ? 1 : 0;
  if (i == t.size()) fail("bad number '" + line + "'");
  __int128 v = 0;
  for (; i < t.size(); ++i) {
    if (t[i] < '0' || t[i] > '9') fail("bad number '" + line.substr(0, 40) + "'");
    v = v * 10 + (t[i] - '0');
    if (v > static_cast<__int128>(std::numeric_limits<int64_t>::max()) + 1) fail("number too large");
  }
  if (t[0] == '-') v = -v;
  if (v > std::numeric_limits<int64_t>::max()) fail("number too large");
  return static_cast<int64_t>(v);
}

// Protocol 0 STRING argument: a Python repr ('...' or "...") with backslash escapes.
std::string parse_repr_string(const std::string& line) {
  if (line.size() < 2 || (line[0] != '\'' && line[0] != '"') || line.back() != line[0])
    fail("STRING argument is not quoted");
  const std::string body = line.substr(1, line.size() - 2);
  std::string out;
  for (size_t i = 0; i < body.size(); ++i) {
    if (body[i] != '\\') {
      out += body[i];
      continue;
    }
    if (++i >= body.size()) fail("STRING ends in a backslash");
    const char c = body[i];
    switch (c) {
      case 'n': out += '\n'; break;
      case 't': out += '\t'; break;
      case 'r': out += '\r'; break;
      case '\\': out += '\\'; break;
      case '\'': out += '\''; break;
      case '"': out += '"'; break;
      case 'x': {
        if (i + 2 >= body.size()) fail("bad \\x escape");
        const std::string hex = body.substr(i + 1, 2);
        char* end = nullptr;
        const long v = std::strtol(hex.c_str(), &end, 16);
        if (hex.size() != 2 || end != hex.c_str() + 2) fail("bad \\x escape");
        out += static_cast<char>(v);
        i += 2;
        break;
      }
      default:
        if (c >= '0' && c <= '7') {
          int v = 0;
          size_t n = 0;
          while (n < 3 && i < body.size() && body[i] >= '0' && body[i] <= '7') v = v * 8 + (body[i++] - '0'), ++n;
          --i;
          out += static_cast<char>(v);
        } else {
          out += '\\';
          out += c;
        }
    }
  }
  return out;
}

// Protocol 0 UNICODE argument: raw-unicode-escape (latin-1 bytes plus \uXXXX / \UXXXXXXXX).
std::string parse_raw_unicode(const std::string& line) {
  std::string out;
  for (size_t i = 0; i < line.size(); ++i) {
    const auto c = static_cast<uint8_t>(line[i]);
    if (c == '\\' && i + 1 < line.size() && (line[i + 1] == 'u' || line[i + 1] == 'U')) {
      const size_t n = line[i + 1] == 'u' ? 4 : 8;
      if (i + 2 + n > line.size()) fail("bad \\u escape");
      const std::string hex = line.substr(i + 2, n);
      char* end = nullptr;
      const unsigned long cp = std::strtoul(hex.c_str(), &end, 16);
      if (end != hex.c_str() + n || cp > 0x10FFFF) fail("bad \\u escape");
      put_utf8(out, static_cast<uint32_t>(cp));
      i += 1 + n;
    } else {
      put_utf8(out, c);
    }
  }
  return out;
}

// Little-endian two's complement -> int (int64 when it fits, else a big int).
PickleValue decode_long(const uint8_t* p, size_t n) {
  if (n == 0) return PickleValue::integer(0);
  const bool negative = (p[n - 1] & 0x80) != 0;
  size_t used = n;
  // Drop redundant sign bytes.
  while (used > 1 && p[used - 1] == (negative ? 0xFF : 0x00) && ((p[used - 2] & 0x80) != 0) == negative) --used;
  if (used <= 8) {
    uint64_t v = negative ? ~uint64_t{0} : 0;
    for (size_t i = 0; i < used; ++i) {
      v &= ~(uint64_t{0xFF} << (8 * i));
      v |= static_cast<uint64_t>(p[i]) << (8 * i);
    }
    return PickleValue::integer(static_cast<int64_t>(v));
  }
  return PickleValue::big_integer(std::string(reinterpret_cast<const char*>(p), used));
}

std::string normalise_module(const std::string& m) {
  if (m == "__builtin__") return "builtins";
  if (m == "copy_reg") return "copyreg";
  return m;
}

std::vector<int64_t> int_tuple(const PickleValue& v, const char* what) {
  if (v.kind() != PickleKind::kTuple && v.kind() != PickleKind::kList) fail(std::string(what) + " is " + v.describe() + ", not a tuple");
  std::vector<int64_t> out;
  out.reserve(v.items().size());
  for (const auto& e : v.items()) {
    if (e.kind() != PickleKind::kInt) fail(std::string(what) + " holds " + e.describe());
    out.push_back(e.as_int());
  }
  return out;
}

class Vm {
 public:
  Vm(const uint8_t* data, size_t size, const PersistentLoader& load, const PickleLimits& limits)
      : p_(data), size_(size), load_(load), limits_(limits) {}

  ~Vm() {
    // Break every reference between the nodes made here, so a cyclic structure built by a
    // hostile file (or the garbage left on the stack and in the memo) is freed without a deep
    // recursive destructor.
    for (auto& n : nodes_)
      if (!keep_.count(n.get())) n->clear_children();
  }

  PickleValue run();
  size_t position() const { return op_pos_; }
  uint8_t opcode() const { return op_; }

 private:
  // --- input ---
  const uint8_t* take(size_t n) {
    if (n > size_ - pos_) fail("truncated pickle: needs " + std::to_string(n) + " more bytes");
    const uint8_t* r = p_ + pos_;
    pos_ += n;
    return r;
  }
  uint64_t read_le(size_t n) {
    const uint8_t* b = take(n);
    uint64_t v = 0;
    for (size_t i = 0; i < n; ++i) v |= static_cast<uint64_t>(b[i]) << (8 * i);
    return v;
  }
  std::string read_string(uint64_t n) {
    if (n > size_ - pos_) fail("truncated pickle: string of " + std::to_string(n) + " bytes");
    const char* b = reinterpret_cast<const char*>(take(static_cast<size_t>(n)));
    return std::string(b, static_cast<size_t>(n));
  }
  std::string read_line() {
    const void* nl = std::memchr(p_ + pos_, '\n', size_ - pos_);
    if (!nl) fail("truncated pickle: missing end of line");
    const size_t n = static_cast<const uint8_t*>(nl) - (p_ + pos_);
    std::string s(reinterpret_cast<const char*>(p_ + pos_), n);
    pos_ += n + 1;
    if (!s.empty() && s.back() == '\r') s.pop_back();
    return s;
  }

  // --- stack ---
  PickleValue track(PickleValue v) {
    nodes_.push_back(v.shared_node());
    return v;
  }
  void push(PickleValue v) {
    if (stack_.size() >= limits_.max_stack) fail("stack deeper than " + std::to_string(limits_.max_stack));
    stack_.push_back(track(std::move(v)));
  }
  PickleValue pop() {
    if (stack_.size() <= stack_floor()) fail("stack underflow");
    PickleValue v = std::move(stack_.back());
    stack_.pop_back();
    return v;
  }
  PickleValue& top() {
    if (stack_.size() <= stack_floor()) fail("stack underflow");
    return stack_.back();
  }
  size_t stack_floor() const { return marks_.empty() ? 0 : marks_.back(); }
  std::vector<PickleValue> pop_mark() {
    if (marks_.empty()) fail("no MARK on the stack");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<PickleValue> items(std::make_move_iterator(stack_.begin() + static_cast<std::ptrdiff_t>(m)),
                                   std::make_move_iterator(stack_.end()));
    stack_.resize(m);
    return items;
  }

  // --- memo ---
  void memo_put(uint64_t index) {
    if (stack_.size() <= stack_floor()) fail("memo store with an empty stack");
    if (memo_.size() >= limits_.max_memo && !memo_.count(index))
      fail("more than " + std::to_string(limits_.max_memo) + " memo entries");
    memo_[index] = stack_.back();
  }
  void memo_get(uint64_t index) {
    auto it = memo_.find(index);
    if (it == memo_.end()) fail("memo index " + std::to_string(index) + " was never stored");
    push(it->second);
  }

  PickleValue call(const PickleValue& callable, const PickleValue& args, int depth = 0);
  PickleValue new_object(const PickleValue& cls, PickleValue args, PickleValue kwargs, ObjectCtor ctor);
  void build();
  void set_items(PickleValue& target, std::vector<PickleValue>& kv);
  void check_result(const PickleValue& root);
  int height(const PickleNode* n, size_t depth, std::unordered_map<const PickleNode*, int>& seen);

  const uint8_t* p_;
  size_t size_;
  size_t pos_ = 0;
  size_t op_pos_ = 0;
  uint8_t op_ = 0;
  const PersistentLoader& load_;
  PickleLimits limits_;
  std::vector<PickleValue> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, PickleValue> memo_;
  std::vector<std::shared_ptr<PickleNode>> nodes_;
  std::unordered_set<const PickleNode*> keep_;  // reachable from the result: left intact
};

PickleValue Vm::new_object(const PickleValue& cls, PickleValue args, PickleValue kwargs, ObjectCtor ctor) {
  if (cls.kind() != PickleKind::kGlobal) fail("class is " + cls.describe() + ", not a global");
  if (cls.module() == "collections" && cls.name() == "OrderedDict") return PickleValue::dict(true);
  if (cls.module() == "builtins" && cls.name() == "dict") return PickleValue::dict(false);
  if (cls.module() == "builtins" && cls.name() == "list") return PickleValue::list();
  if (cls.module() == "builtins" && cls.name() == "set") return PickleValue::set();
  auto obj = PickleValue::object(cls.module(), cls.name(), ctor, std::move(args));
  obj.mutable_object().kwargs = std::move(kwargs);
  return obj;
}

PickleValue Vm::call(const PickleValue& callable, const PickleValue& args, int depth) {
  if (depth > 8) fail("tensor rebuild functions nested too deeply");
  if (callable.kind() != PickleKind::kGlobal) fail("callable is " + callable.describe() + ", not a global");
  if (args.kind() != PickleKind::kTuple) fail("arguments are " + args.describe() + ", not a tuple");
  const std::string& m = callable.module();
  const std::string& n = callable.name();
  const auto& a = args.items();
  const std::string qn = m + "." + n;
  if (m == "collections" && n == "OrderedDict") {
    auto d = PickleValue::dict(true);
    if (a.size() == 1 && a[0].is_sequence()) {
      for (const auto& pair : a[0].items()) {
        if (!pair.is_sequence() || pair.items().size() != 2) fail("OrderedDict argument holds " + pair.describe());
        d.set_item(pair.items()[0], pair.items()[1]);
      }
    } else if (!a.empty()) {
      fail("OrderedDict called with " + args.describe());
    }
    return d;
  }
  if (m == "builtins" && (n == "set" || n == "frozenset")) {
    if (a.empty()) return PickleValue::set({}, n == "frozenset");
    if (a.size() == 1 && a[0].is_sequence()) return PickleValue::set(a[0].items(), n == "frozenset");
  }
  if (m == "builtins" && (n == "bytes" || n == "bytearray") && a.empty()) return PickleValue::bytes("");
  if (m == "_codecs" && n == "encode" && a.size() == 2 && a[0].is_string() && a[1].is_string()) {
    const std::string& enc = a[1].as_string();
    if (enc == "latin1" || enc == "latin-1" || enc == "iso-8859-1") return PickleValue::bytes(utf8_to_latin1(a[0].as_string()));
    if (enc == "utf-8" || enc == "utf8") return PickleValue::bytes(a[0].as_string());
  }
  if (m == "torch._utils" && (n == "_rebuild_tensor_v2" || n == "_rebuild_tensor")) {
    if (a.size() < 4) fail(qn + " needs 4 or more arguments, got " + std::to_string(a.size()));
    if (!a[0].is_tensor()) fail(qn + ": storage argument is " + a[0].describe());
    if (a[1].kind() != PickleKind::kInt) fail(qn + ": storage offset is " + a[1].describe());
    return PickleValue::tensor(view_storage(a[0].as_tensor(), a[1].as_int(), int_tuple(a[2], "size"),
                                            int_tuple(a[3], "stride"), limits_.max_tensor_dims));
  }
  if (m == "torch._utils" && (n == "_rebuild_parameter" || n == "_rebuild_parameter_with_state")) {
    if (a.empty() || !a[0].is_tensor()) fail(qn + ": data argument is " + (a.empty() ? "missing" : a[0].describe()));
    return a[0];
  }
  if (m == "torch._tensor" && (n == "_rebuild_from_type_v2" || n == "_rebuild_from_type")) {
    if (a.size() < 3) fail(qn + " needs 3 or more arguments");
    return call(a[0], a[2], depth + 1);
  }
  // TorchScript archives (torch.jit.save, torch::serialize::OutputArchive) tag typed containers:
  // restore_type_tag(dict_or_list, "Dict[str, Tensor]") and build_{tensor,int,double,bool}list(list)
  // hand back their first argument; the type text is only a hint for the TorchScript compiler.
  if (m == "torch.jit._pickle" && n == "restore_type_tag") {
    if (a.size() != 2 || !a[1].is_string()) fail(qn + " called with " + args.describe());
    return a[0];
  }
  if (m == "torch.jit._pickle" &&
      (n == "build_tensorlist" || n == "build_intlist" || n == "build_doublelist" || n == "build_boollist")) {
    if (a.size() != 1 || a[0].kind() != PickleKind::kList) fail(qn + " called with " + args.describe());
    return a[0];
  }
  if (m == "copyreg" && n == "_reconstructor" && !a.empty() && a[0].kind() == PickleKind::kGlobal)
    return PickleValue::object(a[0].module(), a[0].name(), ObjectCtor::kReduce, args);
  return PickleValue::object(m, n, ObjectCtor::kReduce, args);
}

void Vm::build() {
  PickleValue state = pop();
  PickleValue& inst = top();
  switch (inst.kind()) {
    case PickleKind::kObject: inst.mutable_object().state = std::move(state); return;
    case PickleKind::kDict: inst.set_dict_attributes(std::move(state)); return;
    case PickleKind::kTensor: return;  // tensor subclass state: the data is all we keep
    default: fail("BUILD on " + inst.describe());
  }
}

void Vm::set_items(PickleValue& target, std::vector<PickleValue>& kv) {
  if (kv.size() % 2) fail("odd number of items for SETITEMS");
  if (target.kind() != PickleKind::kDict && target.kind() != PickleKind::kObject)
    fail("SETITEM into " + target.describe());
  for (size_t i = 0; i < kv.size(); i += 2) target.set_item(std::move(kv[i]), std::move(kv[i + 1]));
}

int Vm::height(const PickleNode* n, size_t depth, std::unordered_map<const PickleNode*, int>& seen) {
  if (depth > limits_.max_depth) fail("nesting deeper than " + std::to_string(limits_.max_depth) + " levels");
  auto it = seen.find(n);
  if (it != seen.end()) {
    if (it->second < 0) fail("the structure contains itself (recursive containers are not supported)");
    if (depth + static_cast<size_t>(it->second) > limits_.max_depth)
      fail("nesting deeper than " + std::to_string(limits_.max_depth) + " levels");
    return it->second;
  }
  seen[n] = -1;
  int h = 0;
  auto child = [&](const PickleValue& v) { h = std::max(h, 1 + height(v.node(), depth + 1, seen)); };
  for (const auto& v : n->items) child(v);
  for (const auto& [k, v] : n->entries) child(k), child(v);
  if (n->attributes) child(*n->attributes);
  if (n->object) {
    child(n->object->args);
    child(n->object->kwargs);
    child(n->object->state);
    for (const auto& v : n->object->list_items) child(v);
    for (const auto& [k, v] : n->object->dict_items) child(k), child(v);
  }
  seen[n] = h;
  return h;
}

void Vm::check_result(const PickleValue& root) {
  std::unordered_map<const PickleNode*, int> seen;
  height(root.node(), 0, seen);
  keep_.reserve(seen.size());
  for (const auto& [n, h] : seen) keep_.insert(n);
}

PickleValue Vm::run() {
  while (true) {
    op_pos_ = pos_;
    if (pos_ >= size_) fail("truncated pickle: no STOP opcode");
    op_ = p_[pos_++];
    switch (op_) {
      case 0x80: {  // PROTO
        const uint8_t v = *take(1);
        if (v > 5) fail("unsupported pickle protocol " + std::to_string(v));
        break;
      }
      case 0x95: take(8); break;  // FRAME: framing only, the bytes follow inline
      case '.': {  // STOP
        PickleValue root = pop();
        check_result(root);
        return root;
      }
      case '(':
        if (marks_.size() >= limits_.max_marks) fail("more than " + std::to_string(limits_.max_marks) + " open MARKs");
        marks_.push_back(stack_.size());
        break;
      case '0': pop(); break;
      case '1': pop_mark(); break;
      case '2': push(top()); break;
      case 'N': push(PickleValue::none()); break;
      case 0x88: push(PickleValue::boolean(true)); break;
      case 0x89: push(PickleValue::boolean(false)); break;
      case 'J': push(PickleValue::integer(static_cast<int32_t>(static_cast<uint32_t>(read_le(4))))); break;
      case 'K': push(PickleValue::integer(static_cast<int64_t>(read_le(1)))); break;
      case 'M': push(PickleValue::integer(static_cast<int64_t>(read_le(2)))); break;
      case 0x8a: {  // LONG1
        const size_t n = static_cast<size_t>(read_le(1));
        push(decode_long(take(n), n));
        break;
      }
      case 0x8b: {  // LONG4
        const int32_t n = static_cast<int32_t>(static_cast<uint32_t>(read_le(4)));
        if (n < 0) fail("negative LONG4 length");
        push(decode_long(take(static_cast<size_t>(n)), static_cast<size_t>(n)));
        break;
      }
      case 'I': {
        const std::string line = read_line();
        if (line == "00") push(PickleValue::boolean(false));
        else if (line == "01") push(PickleValue::boolean(true));
        else push(PickleValue::integer(parse_decimal(line)));
        break;
      }
      case 'L': push(PickleValue::integer(parse_decimal(read_line()))); break;
      case 'G': {
        uint64_t bits = 0;
        const uint8_t* b = take(8);
        for (int i = 0; i < 8; ++i) bits = (bits << 8) | b[i];
        double d;
        std::memcpy(&d, &bits, 8);
        push(PickleValue::real(d));
        break;
      }
      case 'F': {
        const std::string line = read_line();
        char* end = nullptr;
        const double d = std::strtod(line.c_str(), &end);
        if (line.empty() || end != line.c_str() + line.size()) fail("bad FLOAT '" + line.substr(0, 40) + "'");
        push(PickleValue::real(d));
        break;
      }
      case 'X': push(PickleValue::string(read_string(read_le(4)))); break;
      case 0x8c: push(PickleValue::string(read_string(read_le(1)))); break;
      case 0x8d: push(PickleValue::string(read_string(read_le(8)))); break;
      case 'V': push(PickleValue::string(parse_raw_unicode(read_line()))); break;
      // Python 2 str: torch.load decodes it as UTF-8 text.
      case 'T': push(PickleValue::string(read_string(read_le(4)))); break;
      case 'U': push(PickleValue::string(read_string(read_le(1)))); break;
      case 'S': push(PickleValue::string(parse_repr_string(read_line()))); break;
      case 'B': push(PickleValue::bytes(read_string(read_le(4)))); break;
      case 'C': push(PickleValue::bytes(read_string(read_le(1)))); break;
      case 0x8e: push(PickleValue::bytes(read_string(read_le(8)))); break;
      case 0x96: push(PickleValue::bytes(read_string(read_le(8)))); break;  // BYTEARRAY8
      case 0x97:
      case 0x98: fail("out-of-band buffers (pickle protocol 5 buffer_callback) are not supported");
      case 0x82:
      case 0x83:
      case 0x84: fail("copyreg extension codes are not supported");
      case ']': push(PickleValue::list()); break;
      case '}': push(PickleValue::dict()); break;
      case ')': push(PickleValue::tuple()); break;
      case 0x8f: push(PickleValue::set()); break;
      case 'l': push(PickleValue::list(pop_mark())); break;
      case 't': push(PickleValue::tuple(pop_mark())); break;
      case 0x91: push(PickleValue::set(pop_mark(), true)); break;
      case 0x85:
      case 0x86:
      case 0x87: {
        const size_t n = op_ - 0x84u;
        if (stack_.size() < stack_floor() + n) fail("stack underflow");
        std::vector<PickleValue> items(std::make_move_iterator(stack_.end() - static_cast<std::ptrdiff_t>(n)),
                                       std::make_move_iterator(stack_.end()));
        stack_.resize(stack_.size() - n);
        push(PickleValue::tuple(std::move(items)));
        break;
      }
      case 'd': {
        auto kv = pop_mark();
        auto d = PickleValue::dict();
        set_items(d, kv);
        push(d);
        break;
      }
      case 'a': {
        PickleValue v = pop();
        PickleValue& l = top();
        if (l.kind() != PickleKind::kList && l.kind() != PickleKind::kObject) fail("APPEND to " + l.describe());
        l.append(std::move(v));
        break;
      }
      case 'e': {
        auto items = pop_mark();
        PickleValue& l = top();
        if (l.kind() != PickleKind::kList && l.kind() != PickleKind::kObject) fail("APPENDS to " + l.describe());
        for (auto& v : items) l.append(std::move(v));
        break;
      }
      case 0x90: {
        auto items = pop_mark();
        PickleValue& s = top();
        if (s.kind() != PickleKind::kSet || s.frozen()) fail("ADDITEMS to " + s.describe());
        for (auto& v : items) s.append(std::move(v));
        break;
      }
      case 's': {
        PickleValue v = pop();
        PickleValue k = pop();
        std::vector<PickleValue> kv{std::move(k), std::move(v)};
        set_items(top(), kv);
        break;
      }
      case 'u': {
        auto kv = pop_mark();
        set_items(top(), kv);
        break;
      }
      case 'c': {
        const std::string module = read_line();
        const std::string name = read_line();
        push(PickleValue::global(normalise_module(module), name));
        break;
      }
      case 0x93: {  // STACK_GLOBAL
        PickleValue name = pop();
        PickleValue module = pop();
        if (!name.is_string() || !module.is_string()) fail("module and name must be str");
        push(PickleValue::global(normalise_module(module.as_string()), name.as_string()));
        break;
      }
      case 'R': {
        PickleValue args = pop();
        PickleValue callable = pop();
        push(call(callable, args));
        break;
      }
      case 0x81: {  // NEWOBJ
        PickleValue args = pop();
        PickleValue cls = pop();
        if (args.kind() != PickleKind::kTuple) fail("NEWOBJ arguments are " + args.describe());
        push(new_object(cls, std::move(args), PickleValue(), ObjectCtor::kNewObj));
        break;
      }
      case 0x92: {  // NEWOBJ_EX
        PickleValue kwargs = pop();
        PickleValue args = pop();
        PickleValue cls = pop();
        if (args.kind() != PickleKind::kTuple || !kwargs.is_dict()) fail("NEWOBJ_EX needs a tuple and a dict");
        push(new_object(cls, std::move(args), std::move(kwargs), ObjectCtor::kNewObjEx));
        break;
      }
      case 'i': {  // INST module\nname\n, args after MARK
        const std::string module = read_line();
        const std::string name = read_line();
        auto args = PickleValue::tuple(pop_mark());
        track(args);
        push(PickleValue::object(normalise_module(module), name, ObjectCtor::kInst, args));
        break;
      }
      case 'o': {  // OBJ: MARK cls args...
        auto items = pop_mark();
        if (items.empty()) fail("OBJ without a class");
        PickleValue cls = items.front();
        auto args = PickleValue::tuple(std::vector<PickleValue>(items.begin() + 1, items.end()));
        track(args);
        push(new_object(cls, args, PickleValue(), ObjectCtor::kInst));
        break;
      }
      case 'b': build(); break;
      case 'Q': {
        PickleValue pid = pop();
        push(load_(pid));
        break;
      }
      case 'P': push(load_(PickleValue::string(read_line()))); break;
      case 'q': memo_put(read_le(1)); break;
      case 'r': memo_put(read_le(4)); break;
      case 0x94: memo_put(memo_.size()); break;
      case 'p': {
        const int64_t i = parse_decimal(read_line());
        if (i < 0) fail("negative memo index");
        memo_put(static_cast<uint64_t>(i));
        break;
      }
      case 'h': memo_get(read_le(1)); break;
      case 'j': memo_get(read_le(4)); break;
      case 'g': {
        const int64_t i = parse_decimal(read_line());
        if (i < 0) fail("negative memo index");
        memo_get(static_cast<uint64_t>(i));
        break;
      }
      default: {
        char buf[8];
        std::snprintf(buf, sizeof buf, "0x%02x", op_);
        fail(std::string("unknown opcode ") + buf);
      }
    }
  }
}

}  // namespace

at::Tensor view_storage(const at::Tensor& storage, int64_t offset, const std::vector<int64_t>& sizes,
                        const std::vector<int64_t>& strides, size_t max_dims) {
  auto bad = [](const std::string& what) { throw PthError("tensor " + what); };
  if (sizes.size() != strides.size())
    bad("has " + std::to_string(sizes.size()) + " sizes but " + std::to_string(strides.size()) + " strides");
  if (sizes.size() > max_dims) bad("has more than " + std::to_string(max_dims) + " dimensions");
  if (offset < 0) bad("storage offset " + std::to_string(offset) + " is negative");
  // Bounds against the real storage (a view passed as "storage" may repeat elements).
  if (storage.element_size() == 0) bad("has an element size of 0");
  const int64_t numel = static_cast<int64_t>(storage.storage().nbytes() / storage.element_size());
  __int128 last = offset;
  __int128 count = 1;
  for (size_t d = 0; d < sizes.size(); ++d) {
    if (sizes[d] < 0) bad("size " + std::to_string(sizes[d]) + " is negative");
    if (strides[d] < 0) bad("stride " + std::to_string(strides[d]) + " is negative");
    count *= sizes[d];
    if (count > (__int128{1} << 62)) bad("has too many elements");
    if (sizes[d] > 0) last += static_cast<__int128>(sizes[d] - 1) * strides[d];
    if (last > (__int128{1} << 62)) bad("reaches past any storage");
  }
  if (count == 0 ? offset > numel : last >= numel)
    bad("needs storage elements up to " + std::to_string(static_cast<int64_t>(count == 0 ? offset : last + 1)) +
        " but the storage holds " + std::to_string(numel));
  try {
    at::Tensor t = at::empty({0}, storage.options());
    t.set_(storage.storage(), offset, sizes, strides);
    return t;
  } catch (const c10::Error& e) {
    throw PthError("tensor view rejected: " + std::string(e.what_without_backtrace()));
  }
}

StorageId parse_storage_id(const PickleValue& pid) {
  if (pid.kind() != PickleKind::kTuple || pid.items().size() != 5)
    throw PthError("persistent id is " + pid.describe() + ", not ('storage', type, key, location, numel)");
  const auto& f = pid.items();
  if (!f[0].is_string() || f[0].as_string() != "storage") throw PthError("persistent id kind is " + f[0].describe());
  StorageId id;
  if (f[1].kind() != PickleKind::kGlobal ||
      !(f[1].module() == "torch" && (storage_class_dtype(f[1].name(), id.dtype) || f[1].name() == "UntypedStorage")))
    throw PthError("unsupported storage type " + f[1].describe());
  if (!f[2].is_string()) throw PthError("storage key is " + f[2].describe());
  if (f[4].kind() != PickleKind::kInt || f[4].as_int() < 0) throw PthError("storage size is " + f[4].describe());
  id.key = f[2].as_string();
  id.numel = f[4].as_int();
  const int64_t item = static_cast<int64_t>(c10::elementSize(id.dtype));
  if (id.numel > (int64_t{1} << 62) / item) throw PthError("storage " + id.key + " is impossibly large");
  id.bytes = static_cast<uint64_t>(id.numel * item);
  return id;
}

at::Tensor storage_tensor(const StorageId& id, const c10::Storage& storage, const std::string& record,
                          const at::Tensor& earlier) {
  if (earlier.defined()) {
    if (earlier.scalar_type() != id.dtype) throw PthError("storage " + id.key + " is used with two dtypes");
    if (earlier.numel() != id.numel) throw PthError("storage " + id.key + " is used with two sizes");
  }
  if (storage.nbytes() < id.bytes)
    throw PthError("storage record " + record + " holds " + std::to_string(storage.nbytes()) + " bytes but " +
                   std::to_string(id.numel) + " " + c10::toString(id.dtype) + " elements need " +
                   std::to_string(id.bytes));
  at::Tensor whole = at::empty({0}, at::TensorOptions().dtype(id.dtype));
  whole.set_(storage, 0, {id.numel}, {1});
  return whole;
}

PickleValue unpickle(const uint8_t* data, size_t size, const PersistentLoader& load_persistent,
                     const PickleLimits& limits) {
  Vm vm(data, size, load_persistent, limits);
  auto where = [&]() {
    const char* name = opcode_name(vm.opcode());
    return "offset " + std::to_string(vm.position()) + (name ? std::string(" (") + name + ")" : std::string()) + ": ";
  };
  // Messages stay on one line whatever names or strings the file holds.
  auto one_line = [](std::string m) {
    const auto nl = m.find('\n');
    if (nl != std::string::npos && m.find("Exception raised from") != std::string::npos) m.resize(nl);
    for (auto& c : m)
      if (static_cast<unsigned char>(c) < 0x20) c = '?';
    return m;
  };
  try {
    return vm.run();
  } catch (const VmError& e) {
    throw PthError(one_line(where() + e.what));
  } catch (const PthError& e) {
    throw PthError(one_line(where() + e.what()));
  } catch (const c10::Error& e) {
    throw PthError(one_line(where() + e.what_without_backtrace()));
  } catch (const std::bad_alloc&) {
    throw PthError(where() + "out of memory");
  } catch (const std::exception& e) {
    throw PthError(one_line(where() + e.what()));
  }
}

}  // namespace limoe::io::pth

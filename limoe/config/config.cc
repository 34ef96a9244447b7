// Config composition and strict reading.
#include "limoe/config/config.h"

#include <cmath>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::config {
namespace {

namespace fs = std::filesystem;

// nlohmann's text without its "[json.exception.parse_error.101] " tag.
std::string plain_json_error(const nlohmann::json::exception& e) {
  std::string m = e.what();
  if (m.rfind("[json.exception.", 0) == 0) {
    const auto close = m.find("] ");
    if (close != std::string::npos) m.erase(0, close + 2);
  }
  return m;
}

// A SAX pass before the DOM parse: nlohmann keeps the last of duplicate keys without a word and
// reports an overflowing number (1e999) without saying where; this names the key path of both.
class ConfigCheck {
 public:
  explicit ConfigCheck(std::string file) : file_(std::move(file)) {}
  const std::string& problem() const { return problem_; }

  bool null() { return value(); }
  bool boolean(bool) { return value(); }
  bool number_integer(Json::number_integer_t) { return value(); }
  bool number_unsigned(Json::number_unsigned_t) { return value(); }
  bool number_float(Json::number_float_t v, const std::string& text) {
    if (!std::isfinite(v)) return fail(path() + ": the number " + text + " is not finite (too large for a double)");
    return value();
  }
  bool string(std::string&) { return value(); }
  bool binary(Json::binary_t&) { return value(); }
  bool start_object(std::size_t) {
    if (frames_.size() >= kMaxDepth) return too_deep();
    frames_.push_back({true, "", 0, {}});
    return true;
  }
  bool key(std::string& k) {
    Frame& f = frames_.back();
    f.key = k;
    if (!f.keys.insert(k).second)
      return fail(path() + ": the key \"" + k + "\" is given twice in one object (JSON would keep only the last); "
                  "remove one");
    return true;
  }
  bool end_object() {
    frames_.pop_back();
    return value();
  }
  bool start_array(std::size_t) {
    if (frames_.size() >= kMaxDepth) return too_deep();
    frames_.push_back({false, "", 0, {}});
    return true;
  }
  bool end_array() {
    frames_.pop_back();
    return value();
  }
  bool parse_error(std::size_t, const std::string& token, const nlohmann::detail::exception& e) {
    // Syntax errors are left to the DOM parse (it gives the line); overflow is ours.
    if (e.id == 406) return fail(path() + ": the number " + token + " is too large for a double");
    syntax_error_ = true;
    return false;
  }
  bool syntax_error() const { return syntax_error_; }

 private:
  struct Frame {
    bool object;
    std::string key;
    size_t index;
    std::set<std::string> keys;
  };
  // Merging `_base_` files and dropping `_delete_` markers recurse once per level, so a file
  // nested 10^5 deep (a few hundred kB) would overflow the stack; real configs nest < 10 levels.
  static constexpr size_t kMaxDepth = 100;
  bool too_deep() {
    return fail("values are nested more than " + std::to_string(kMaxDepth) + " levels deep (objects or arrays inside " +
                "each other); a config never is, the file is corrupt");
  }
  bool value() {
    if (!frames_.empty() && !frames_.back().object) ++frames_.back().index;
    return true;
  }
  bool fail(const std::string& what) {
    if (problem_.empty()) problem_ = file_ + ": " + what;
    return false;
  }
  std::string path() const {
    std::string p;
    for (const auto& f : frames_) {
      if (f.object) {
        if (!f.key.empty() || &f != &frames_.back()) p += (p.empty() ? "" : ".") + f.key;
      } else {
        p += "[" + std::to_string(f.index) + "]";
      }
    }
    return p.empty() ? "<root>" : p;
  }

  std::string file_;
  std::string problem_;
  std::vector<Frame> frames_;
  bool syntax_error_ = false;
};

Json parse_file(const std::string& path) {
  const std::string text = io::read_file(path);
  {
    ConfigCheck check(path);
    const bool ok = Json::sax_parse(text, &check);
    if (!ok && !check.problem().empty()) throw std::runtime_error(check.problem());
  }
  try {
    return Json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is the offset; turn it into a line number for humans.
    size_t line = 1;
    for (size_t i = 0; i < std::min<size_t>(e.byte, text.size()); ++i) line += text[i] == '\n';
    throw std::runtime_error(path + ": invalid JSON near line " + std::to_string(line) + ": " + plain_json_error(e));
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path + ": invalid JSON: " + plain_json_error(e));
  }
}

Json load_recursive(const fs::path& path, std::vector<std::string>& stack);

// The base list of a "_base_" value at `where` in `file`: one string or a list of strings.
std::vector<std::string> base_entries(const Json& bases, const std::string& file, const std::string& where) {
  if (bases.is_string()) return {bases.get<std::string>()};
  if (!bases.is_array()) throw std::runtime_error(file + ": " + where + "\"_base_\" must be a string or a list of strings");
  std::vector<std::string> out;
  for (const auto& b : bases) {
    if (!b.is_string()) throw std::runtime_error(file + ": " + where + "\"_base_\" entries must be strings");
    out.push_back(b.get<std::string>());
  }
  return out;
}

// One nested base "FILE#a.b": FILE (relative to `from`) resolved, then its subtree at the JSON
// path a.b (the whole file without "#"). The subtree must be an object: it is the base the
// nested object's own keys merge onto.
Json nested_base(const std::string& spec, const fs::path& from, const std::string& where, std::vector<std::string>& stack) {
  const auto hash = spec.find('#');
  const std::string file = spec.substr(0, hash);
  Json node = load_recursive(from.parent_path() / file, stack);
  if (hash != std::string::npos) {
    const std::string selector = spec.substr(hash + 1);
    size_t start = 0;
    while (start <= selector.size()) {
      const size_t dot = std::min(selector.find('.', start), selector.size());
      const std::string key = selector.substr(start, dot - start);
      if (key.empty() || !node.is_object() || !node.contains(key))
        throw std::runtime_error(from.string() + ": " + where + "\"_base_\": \"" + spec + "\": " + file +
                                 " has no key path \"" + selector + "\"");
      Json next = node[key];
      node = std::move(next);
      start = dot + 1;
    }
  }
  if (!node.is_object())
    throw std::runtime_error(from.string() + ": " + where + "\"_base_\": \"" + spec + "\" is not a JSON object");
  return node;
}

// Resolves every "_base_" held by an object below the top of `j` (the top one is the file's own,
// load_recursive's): depth-first, the named subtrees merge in list order, the object's own keys
// (their nested bases resolved first) on top. `where` is the JSON path of `j` ("" or "a.b.").
void resolve_nested_bases(Json& j, const std::string& where, const fs::path& file, std::vector<std::string>& stack) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!it.value().is_object()) continue;
    const std::string here = where + it.key() + ".";
    Json& obj = it.value();
    resolve_nested_bases(obj, here, file, stack);
    if (!obj.contains("_base_")) continue;
    Json merged = Json::object();
    for (const auto& spec : base_entries(obj["_base_"], file.string(), here))
      merge_into(merged, nested_base(spec, file, here, stack));
    obj.erase("_base_");
    // "_delete_" speaks of what the object inherits from the file's own bases, not of its nested
    // base: the own keys merge onto the nested base, and the marker stays for the merge after.
    const bool replaces = obj.contains("_delete_") && obj["_delete_"] == true;
    obj.erase("_delete_");
    merge_into(merged, obj);
    if (replaces) merged["_delete_"] = true;
    obj = std::move(merged);
  }
}

Json load_recursive(const fs::path& path, std::vector<std::string>& stack) {
  const std::string canon = fs::weakly_canonical(path).string();
  // The stack holds the files being loaded, outermost first: meeting one again is a cycle, named
  // by the chain of files that closes it (each is one `_base_` of the one before).
  for (size_t i = 0; i < stack.size(); ++i)
    if (stack[i] == canon) {
      std::string chain;
      for (size_t j = i; j < stack.size(); ++j) chain += stack[j] + " -> ";
      throw std::runtime_error(canon + ": \"_base_\" cycle: " + chain + canon + " (a config cannot be its own base)");
    }
  if (!fs::exists(path)) {
    const std::string from = stack.empty() ? "" : " (a \"_base_\" of " + stack.back() + ")";
    throw std::runtime_error(path.string() + ": config file not found" + from);
  }
  stack.push_back(canon);
  Json self = parse_file(path.string());
  if (!self.is_object()) throw std::runtime_error(path.string() + ": a config must be a JSON object");
  Json merged = Json::object();
  if (self.contains("_base_")) {
    for (const auto& b : base_entries(self["_base_"], path.string(), ""))
      merge_into(merged, load_recursive(path.parent_path() / b, stack));
    self.erase("_base_");
  }
  resolve_nested_bases(self, "", path, stack);
  merge_into(merged, self);
  stack.pop_back();
  return merged;
}

void strip_delete_markers(Json& j) {
  if (!j.is_object()) return;
  j.erase("_delete_");
  for (auto& [k, v] : j.items()) strip_delete_markers(v);
}

}  // namespace

void merge_into(Json& base, const Json& top) {
  if (!top.is_object() || !base.is_object() || (top.contains("_delete_") && top["_delete_"] == true)) {
    base = top;
    strip_delete_markers(base);
    return;
  }
  for (auto it = top.begin(); it != top.end(); ++it) {
    if (base.contains(it.key()) && base[it.key()].is_object() && it.value().is_object())
      merge_into(base[it.key()], it.value());
    else {
      base[it.key()] = it.value();
      strip_delete_markers(base[it.key()]);
    }
  }
}

Json load_config(const std::string& path) {
  std::vector<std::string> stack;
  return load_recursive(fs::path(path), stack);
}

void apply_override(Json& cfg, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument("--set " + assignment + ": expected key.path=value");
  const std::string key = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  Json value;
  try {
    value = Json::parse(text);
  } catch (const nlohmann::json::parse_error&) {
    value = text;
  } catch (const nlohmann::json::exception&) {
    // e.g. 1e999: a number, but none a double holds.
    throw std::invalid_argument("--set " + assignment + ": the number " + text + " is too large for a double");
  }
  Json* node = &cfg;
  size_t start = 0;
  while (true) {
    const auto dot = key.find('.', start);
    const std::string part = key.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (part.empty()) throw std::invalid_argument("--set " + assignment + ": empty key in path");
    if (!node->is_object()) throw std::invalid_argument("--set " + assignment + ": '" + key.substr(0, start ? start - 1 : 0) + "' is not an object");
    if (dot == std::string::npos) {
      (*node)[part] = value;
      return;
    }
    node = &(*node)[part];
    if (node->is_null()) *node = Json::object();
    start = dot + 1;
  }
}

Json resolve_config(const std::string& path, const std::vector<std::string>& overrides) {
  Json cfg = load_config(path);
  for (const auto& o : overrides) apply_override(cfg, o);
  return cfg;
}

ConfigObject::ConfigObject(const Json& obj, std::string path, std::string source)
    : obj_(&obj), path_(std::move(path)), source_(std::move(source)) {
  if (!obj.is_object())
    throw std::runtime_error(source_ + ": " + (path_.empty() ? std::string("<root>") : path_) +
                             ": expected an object, got " + obj.type_name());
}

bool ConfigObject::has(const std::string& key) const { return obj_->contains(key); }

const Json& ConfigObject::at(const std::string& key) {
  mark(key);
  if (!has(key)) fail(key, "missing required key");
  return (*obj_)[key];
}

ConfigObject ConfigObject::object(const std::string& key) {
  const Json& v = at(key);
  if (!v.is_object()) fail(key, std::string("expected an object, got ") + v.type_name());
  return ConfigObject(v, key_path(key), source_);
}

const Json& ConfigObject::raw(const std::string& key) { return at(key); }

void ConfigObject::fail(const std::string& key, const std::string& problem) const {
  throw std::runtime_error(source_ + ": " + key_path(key) + ": " + problem);
}

void ConfigObject::finish() const {
  for (auto it = obj_->begin(); it != obj_->end(); ++it) {
    if (read_.count(it.key())) continue;
    std::string known;
    for (const auto& k : read_) known += (known.empty() ? "" : ", ") + k;
    fail(it.key(), "unknown key (known here: " + (known.empty() ? std::string("none") : known) + ")");
  }
}

}  // namespace limoe::config

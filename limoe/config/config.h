// JSON configs: "_base_" composition, --set overrides, and strict typed reading that rejects
// unknown keys naming their JSON path. Not for: the meaning of any field (each stage's typed
// config struct reads exactly the fields it uses).
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <set>
#include <type_traits>
#include <string>
#include <vector>

namespace limoe::config {

using Json = nlohmann::json;

// Loads `path`, resolving "_base_" (a string or a list of paths relative to the file) depth-first:
// bases merge in list order, then the file's own keys on top. Objects merge key by key; any other
// value (arrays included) replaces. An object holding "_delete_": true replaces instead of merging.
// Nested bases: an object below the top may hold its own "_base_" ("FILE" or "FILE#a.b", or a list):
// the object of FILE (relative to this file) at the key path a.b (the whole file without "#") is
// the base its own keys merge onto, e.g. "backbone": {"_base_": "_base_/models/frnet.json#model.backbone"}.
// Cycles, missing files and JSON syntax errors throw naming the file (and line for syntax errors);
// so do a key given twice in one object and a number too large for a double (e.g. 1e999), both
// naming the key's JSON path (docs/reliability.md section 4).
Json load_config(const std::string& path);

// Applies "a.b.c=value" on top of cfg. The value is parsed as JSON when it parses ("3", "true",
// "[1,2]", "\"x\""), else taken as a string. Intermediate objects are created as needed.
void apply_override(Json& cfg, const std::string& assignment);

// load_config + every override in order: the precedence is base files < the file < --set.
Json resolve_config(const std::string& path, const std::vector<std::string>& overrides);

// Deep merge of `top` onto `base` (the rule of load_config).
void merge_into(Json& base, const Json& top);

// Strict reader over one JSON object: every key read is marked; finish() throws for the rest.
// Errors read "<source>: <json.path>: <problem>".
class ConfigObject {
 public:
  ConfigObject(const Json& obj, std::string path, std::string source);

  bool has(const std::string& key) const;
  template <typename T>
  T get(const std::string& key, const T& fallback) {
    if (!has(key)) {
      mark(key);
      return fallback;
    }
    return require<T>(key);
  }
  template <typename T>
  T require(const std::string& key) {
    const Json& v = at(key);
    const std::string problem = number_problem<T>(v);
    if (!problem.empty()) fail(key, problem);
    try {
      return v.get<T>();
    } catch (const nlohmann::json::exception&) {
      fail(key, "expected " + type_name<T>() + ", got " + std::string(v.type_name()) + " " + v.dump());
    }
  }
  // A nested object (must be an object). The child shares nothing: call finish() on it too.
  ConfigObject object(const std::string& key);
  // The raw value (marked as read), e.g. to hand a sub-tree to another reader.
  const Json& raw(const std::string& key);
  // Throws when a key was never read ("unknown key"), listing the known ones.
  void finish() const;

  [[noreturn]] void fail(const std::string& key, const std::string& problem) const;
  const std::string& path() const { return path_; }
  const std::string& source() const { return source_; }
  std::string key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

 private:
  const Json& at(const std::string& key);
  void mark(const std::string& key) { read_.insert(key); }
  template <typename T>
  static std::string type_name();
  // Why a JSON number cannot become a T without changing its value ("" when it can): a float
  // for an integer (2.5), a value outside T's range, a negative value for an unsigned T, a
  // non-finite number; element by element for std::vector.
  template <typename T>
  static std::string number_problem(const Json& v);

  const Json* obj_;
  std::string path_;
  std::string source_;
  std::set<std::string> read_;
};

template <typename T>
std::string ConfigObject::type_name() {
  if constexpr (std::is_same_v<T, bool>) return "a boolean";
  else if constexpr (std::is_integral_v<T>) return "an integer";
  else if constexpr (std::is_floating_point_v<T>) return "a number";
  else if constexpr (std::is_same_v<T, std::string>) return "a string";
  else return "a value of another type";
}

template <typename T>
struct IsStdVector : std::false_type {};
template <typename U, typename A>
struct IsStdVector<std::vector<U, A>> : std::true_type {};

template <typename T>
std::string ConfigObject::number_problem(const Json& v) {
  if constexpr (IsStdVector<T>::value) {
    if (!v.is_array()) return "";
    for (size_t i = 0; i < v.size(); ++i) {
      const std::string p = number_problem<typename T::value_type>(v[i]);
      if (!p.empty()) return "element [" + std::to_string(i) + "]: " + p;
    }
    return "";
  } else if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    using L = std::numeric_limits<T>;
    const std::string range = "[" + std::to_string(L::min()) + ", " + std::to_string(L::max()) + "]";
    if (v.is_number_float()) {
      const double d = v.get<double>();
      if (!std::isfinite(d) || d != std::trunc(d)) return "expected an integer, got " + v.dump();
      if (!(d >= static_cast<double>(L::min()) && d < static_cast<double>(L::max()) + 1.0))
        return "the integer " + v.dump() + " is outside " + range;
    } else if (v.is_number_unsigned()) {
      if constexpr (sizeof(T) < sizeof(uint64_t) || std::is_signed_v<T>) {
        if (v.get<uint64_t>() > static_cast<uint64_t>(L::max())) return "the integer " + v.dump() + " is outside " + range;
      }
    } else if (v.is_number_integer()) {
      const int64_t n = v.get<int64_t>();
      if constexpr (std::is_unsigned_v<T>) {
        if (n < 0) return "expected a non-negative integer, got " + v.dump();
      } else if constexpr (sizeof(T) < sizeof(int64_t)) {
        if (n < static_cast<int64_t>(L::min()) || n > static_cast<int64_t>(L::max()))
          return "the integer " + v.dump() + " is outside " + range;
      }
    }
    return "";
  } else if constexpr (std::is_floating_point_v<T>) {
    if (v.is_number_float() && !std::isfinite(v.get<double>())) return "expected a finite number, got " + v.dump();
    if (v.is_number_float() && std::is_same_v<T, float> && std::abs(v.get<double>()) > std::numeric_limits<float>::max())
      return "the number " + v.dump() + " overflows a 32-bit float";
    return "";
  } else {
    return "";
  }
}

}  // namespace limoe::config

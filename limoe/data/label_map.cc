// LabelMap: JSON loading with strict checks, and the raw -> train lookup.
#include "limoe/data/label_map.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "limoe/data/file_bytes.h"
#include "limoe/io/resources.h"

namespace limoe::data {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& origin, const std::string& what) {
  throw std::runtime_error(origin + ": " + what);
}

// Raw ids are written as JSON object keys, so they arrive as strings; only plain decimals count.
int64_t parse_raw_id(const std::string& key, const std::string& origin) {
  if (key.empty() || key.size() > 12 ||
      !std::all_of(key.begin(), key.end(), [](char c) { return c >= '0' && c <= '9'; }))
    fail(origin, "map key '" + key + "' is not a non-negative decimal raw id");
  return std::stoll(key);
}

bool looks_like_path(const std::string& s) {
  return s.find('/') != std::string::npos ||
         (s.size() > 5 && s.compare(s.size() - 5, 5, ".json") == 0);
}

}  // namespace

int64_t LabelMap::class_index(const std::string& class_name) const {
  for (size_t i = 0; i < class_names.size(); ++i)
    if (class_names[i] == class_name) return static_cast<int64_t>(i);
  throw std::runtime_error("label map '" + name + "': no class named '" + class_name + "'");
}

at::Tensor LabelMap::map(const at::Tensor& raw, const std::string& source) const {
  if (!raw.defined() || raw.dim() != 1)
    throw std::runtime_error(source + ": raw labels must be a 1-D tensor");
  if (at::isFloatingType(raw.scalar_type()) || raw.scalar_type() == at::kBool)
    throw std::runtime_error(source + ": raw labels must have an integer dtype");
  const at::Tensor in = raw.to(at::kLong).contiguous();
  const int64_t n = in.numel();
  at::Tensor out = at::empty({n}, at::kLong);
  const int64_t* src = in.data_ptr<int64_t>();
  int64_t* dst = out.data_ptr<int64_t>();
  const int64_t unknown_value = unknown_is_ignore ? ignore_index() : -1;

  // A dense table is the fast path; raw ids are small in every dataset we know (<= 259, 31, ...).
  int64_t max_key = -1;
  for (const auto& kv : raw_to_train) max_key = std::max(max_key, kv.first);
  std::vector<int64_t> lut;
  const bool dense = max_key < (int64_t(1) << 20);
  if (dense) {
    lut.assign(static_cast<size_t>(max_key + 1), -1);
    for (const auto& kv : raw_to_train) lut[static_cast<size_t>(kv.first)] = kv.second;
  }
  int64_t bad_count = 0, first_bad = -1, bad_id = 0;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t r = src[i];
    int64_t t = -1;
    if (dense) {
      if (r >= 0 && r <= max_key) t = lut[static_cast<size_t>(r)];
    } else if (auto it = raw_to_train.find(r); it != raw_to_train.end()) {
      t = it->second;
    }
    if (t < 0) {
      t = unknown_value;
      if (t < 0) {
        if (bad_count++ == 0) { first_bad = i; bad_id = r; }
      }
    }
    dst[i] = t;
  }
  if (bad_count > 0)
    throw std::runtime_error(source + ": unknown raw label id " + std::to_string(bad_id) +
                             " at index " + std::to_string(first_bad) + " (" +
                             std::to_string(bad_count) + " points with ids not in label map '" +
                             name + "')");
  return out;
}

LabelMap LabelMap::from_json_text(const std::string& text, const std::string& origin) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    fail(origin, std::string("malformed JSON: ") + e.what());
  }
  if (!j.is_object()) fail(origin, "label map must be a JSON object");
  static const std::set<std::string> kKnown{"name", "classes", "map", "unknown", "raw_names",
                                            "description", "source"};
  for (const auto& item : j.items())
    if (!kKnown.count(item.key())) fail(origin, "unknown key '" + item.key() + "'");

  LabelMap m;
  m.path = origin;
  if (!j.contains("name") || !j["name"].is_string()) fail(origin, "'name' must be a string");
  m.name = j["name"].get<std::string>();
  if (!j.contains("classes") || !j["classes"].is_array() || j["classes"].empty())
    fail(origin, "'classes' must be a non-empty array of class names");
  std::set<std::string> seen;
  for (const auto& c : j["classes"]) {
    if (!c.is_string()) fail(origin, "'classes' entries must be strings");
    const auto s = c.get<std::string>();
    if (s == "ignore") fail(origin, "'ignore' is reserved and cannot be a class name");
    if (!seen.insert(s).second) fail(origin, "class '" + s + "' is listed twice");
    m.class_names.push_back(s);
  }
  const int64_t c = m.num_classes();
  if (!j.contains("map") || !j["map"].is_object() || j["map"].empty())
    fail(origin, "'map' must be a non-empty object {\"raw id\": train id | class name | \"ignore\"}");
  for (const auto& item : j["map"].items()) {
    const int64_t raw = parse_raw_id(item.key(), origin);
    const auto& v = item.value();
    int64_t train = -1;
    if (v.is_number_integer()) {
      train = v.get<int64_t>();
      if (train < 0 || train > c)
        fail(origin, "map." + item.key() + " = " + std::to_string(train) + " is outside [0, " +
                         std::to_string(c) + "] (" + std::to_string(c) + " = ignore)");
    } else if (v.is_string()) {
      const auto s = v.get<std::string>();
      if (s == "ignore") {
        train = c;
      } else {
        auto it = std::find(m.class_names.begin(), m.class_names.end(), s);
        if (it == m.class_names.end())
          fail(origin, "map." + item.key() + " names unknown class '" + s + "'");
        train = it - m.class_names.begin();
      }
    } else {
      fail(origin, "map." + item.key() + " must be a train id, a class name or \"ignore\"");
    }
    m.raw_to_train[raw] = train;
  }
  if (j.contains("unknown")) {
    const auto& u = j["unknown"];
    if (!u.is_string() || (u != "error" && u != "ignore"))
      fail(origin, "'unknown' must be \"error\" or \"ignore\"");
    m.unknown_is_ignore = u == "ignore";
  }
  if (j.contains("raw_names")) {
    if (!j["raw_names"].is_object()) fail(origin, "'raw_names' must be an object");
    for (const auto& item : j["raw_names"].items()) {
      if (!item.value().is_string()) fail(origin, "raw_names." + item.key() + " must be a string");
      const int64_t raw = parse_raw_id(item.key(), origin);
      if (!m.raw_to_train.count(raw))
        fail(origin, "raw_names." + item.key() + " names a raw id that 'map' does not list");
      m.raw_names[raw] = item.value().get<std::string>();
    }
  }
  return m;
}

LabelMap LabelMap::load(const std::string& name_or_path) {
  if (name_or_path.empty()) throw std::runtime_error("label map: empty name");
  fs::path file;
  if (looks_like_path(name_or_path)) {
    file = name_or_path;
  } else {
    file = io::find_resource_file(io::resource_dirs("label_maps", "LIMOE_LABEL_MAP_DIR"), {name_or_path + ".json"},
                                  "label map '" + name_or_path + "'");
  }
  return from_json_text(read_file_text(file.string(), "label map"), file.string());
}

}  // namespace limoe::data

// Raw dataset label ids -> training ids, loaded from JSON files in configs/label_maps/.
// Not for: reading label files (the readers do that) or class colours and metrics.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

namespace limoe::data {

// One dataset's label convention. Train ids are 0..C-1; ignore_index() == C (docs/architecture.md §3).
struct LabelMap {
  std::string name;                                 // e.g. "semantickitti"
  std::string path;                                 // JSON file it came from ("" when built in code)
  std::vector<std::string> class_names;             // train classes 0..C-1
  std::unordered_map<int64_t, int64_t> raw_to_train;// every known raw id -> train id or ignore
  std::map<int64_t, std::string> raw_names;         // optional names of raw ids (for inspect)
  bool unknown_is_ignore = false;                   // "unknown": "ignore" instead of "error"

  int64_t num_classes() const { return static_cast<int64_t>(class_names.size()); }
  int64_t ignore_index() const { return num_classes(); }

  // raw: [N] any integer dtype: raw ids. Returns [N] int64 train ids (ignore_index for ignored).
  // An unknown raw id throws std::runtime_error naming `source`, the id and this map.
  at::Tensor map(const at::Tensor& raw, const std::string& source) const;

  // Train id of a class name; throws naming the map when absent.
  int64_t class_index(const std::string& class_name) const;

  // `name_or_path`: a bare name ("semantickitti", "nuscenes", "synthetic") is looked up as
  // <dir>/<name>.json in $LIMOE_LABEL_MAP_DIR, <source>/configs/label_maps and
  // <exe>/../share/limoe/configs/label_maps; anything with '/' or ending in ".json" is a path.
  static LabelMap load(const std::string& name_or_path);

  // Parses the JSON text (format in configs/label_maps/README.md); `origin` names it in errors.
  static LabelMap from_json_text(const std::string& text, const std::string& origin);
};

}  // namespace limoe::data

// The upstream checkpoint formats `limoe_train convert` knows (docs/interop.md): which net of ours
// computes the same function, with which config per dataset, and how each key is named upstream.
// Not for: the file I/O or the conversion steps (convert.h).
#pragma once

#include <string>
#include <vector>

#include "stages/convert/key_rules.h"

namespace limoe::stages::convert {

// One dataset variant of a format: chosen by the rows of the upstream head (or --dataset).
struct FormatVariant {
  std::string dataset;           // "semantickitti" | "nuscenes"
  int64_t head_rows = 0;         // rows of the upstream classifier (some count the ignore class)
  std::string model_config;      // configs/_base_/models/upstream/<file>: model.backbone of ours
  std::string label_map;         // our label map of that dataset
  std::string requires_key;      // backbone-only formats: the variant applies when this key exists
};

struct UpstreamFormat {
  std::string name;         // "mmdet3d-minkunet34", ...
  std::string description;  // one line for --help and errors
  std::vector<std::string> net_types;  // our backbone types that can hold it ("minkunet34", ...)
  // Whole segmentor (backbone + classifier) or the backbone alone (stage-1 checkpoints: init_from).
  bool backbone_only = false;
  std::vector<FormatVariant> variants;
  std::string head_key;     // upstream key whose dim 0 gives head_rows ("" for backbone_only)
  std::string probe_key;    // a key every file of the format has (finds its prefix); "" = head_key
  // Our model-level key ("backbone.stem.0.conv.weight", "head_3d.weight") -> upstream key.
  std::vector<KeyRule> rules;
  // Upstream keys that are not weights of the function (e.g. a SyncBN's extra buffers): skipped
  // on import, never written on export. Regexes over the upstream key.
  std::vector<std::regex> ignored_upstream;
  // Key prefixes a file may carry in front of the expected keys (tried in order, after DDP's
  // "module."), e.g. a stage-1 file saving the net under "model_points.".
  std::vector<std::string> accepted_prefixes;
  // Upstream's state_dict order when it differs from our module order: upstream keys are grouped
  // by the first of these prefixes they start with (in this order), each group in our module
  // order. Empty: our module order is upstream's.
  std::vector<std::string> upstream_order;
};

// Every format, in a fixed order.
const std::vector<UpstreamFormat>& upstream_formats();
// Throws std::invalid_argument listing the known names when `name` is unknown.
const UpstreamFormat& find_format(const std::string& name);
std::string format_names();

}  // namespace limoe::stages::convert

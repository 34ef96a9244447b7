// `limoe_train analyze --similarity`: feature-similarity maps as in the paper's qualitative
// figures. One query point of one scan; for every feature set of every checkpoint
// (feature_sources.h) the cosine similarity of each LiDAR point's feature to the query's, drawn
// from above (BEV) and on the range image, and, where a 2D teacher shares the feature space, of
// each image pixel's feature to the query point's. Not for: expert loadings (analyze.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "limoe/data/scan.h"
#include "limoe/viz/bev.h"
#include "limoe/viz/range_image.h"

namespace limoe::stages::analysis {

struct SimilarityOptions {
  std::vector<std::string> checkpoints;  // files or work folders, in the order of the file names
  // A scan file (every format of docs/formats.md §4), a folder of them (sorted by name) or a
  // dataset root (sequences/ or v1.0-*/; its cameras and images are loaded).
  std::string input;
  int64_t scan = 0;           // which scan of a folder / dataset (0-based)
  std::string scan_id;        // or its dataset id / file stem (wins over `scan` when set)
  std::string label_map;      // dataset roots: their label map ("" = dataset.json / the layout's)
  int64_t query = -1;         // point row of the scan; < 0: query_xyz, else the default rule
  std::optional<std::array<double, 3>> query_xyz;
  std::string image_encoder;  // a stage-1 checkpoint: the 2D teacher of CML students
  std::string out_dir;
  viz::BevOptions bev{50.0, 0.1, 1, viz::Rgb{0, 0, 0}};  // black background, 3 x 3 splats
  viz::RangeImageOptions range;
  // Colours span each map's 2nd..98th percentile instead of -1..1 (barely trained nets give
  // similarities bunched near 1).
  bool stretch = false;
};

// Which point is the query, and by what rule.
struct QueryChoice {
  int64_t index = 0;
  std::string rule;  // "--query", "--query-xyz", "camera centre <name>", "nearest (10, 0, 0)"
};

// `query` >= 0: that row (throws naming the scan and its point count when out of range);
// `xyz`: the point nearest it (lowest row on ties); else the default rule: the point that
// projects nearest the centre of the first camera with a known size (depth > 1 m), else the point
// nearest (10, 0, 0) m (ahead of the sensor). Throws for an empty scan.
QueryChoice choose_query(const data::Scan& scan, int64_t query, const std::optional<std::array<double, 3>>& xyz);

// The scan options.input / scan / scan_id name (see SimilarityOptions); throws naming the input.
data::Scan read_similarity_scan(const SimilarityOptions& options);

struct SimilarityResult {
  std::vector<std::string> files;  // every PNG, then similarity.json and similarity.md
  nlohmann::json index;            // what similarity.json holds
};

// Writes <out>/<k>-<source name>_bev.png, _range.png and _image_<camera>.png (k: 1-based position
// of the checkpoint), similarity.json and similarity.md. Colours: viridis (limoe/viz/colormap.h)
// over -1..1 (or each map's 2nd..98th percentile with `stretch`); the query marked by a red square. Images:
// 70 % colour over 30 % of the grey camera image at the teacher's network size. Throws: a bad
// checkpoint, an out-of-range query, --image-encoder with a scan that has no camera images, a
// teacher whose D differs from the features'.
SimilarityResult write_similarity_maps(const SimilarityOptions& options);

}  // namespace limoe::stages::analysis

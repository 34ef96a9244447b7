// Expert loadings of a mixture: MoE gates accumulated per bin of a point property (beam, distance
// to the ego, semantic class), written as CSV and as PNG bar charts like the paper's expert-loading
// figures. Not for: computing the gates (MoELayer) or choosing which run to analyse (analyze.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

#include "limoe/config/config.h"

namespace limoe::stages::analysis {

// Beam id of each point. "ring": the scan's ring column (nuScenes .pcd.bin; ring 0 = bottom beam on
// the HDL-32E); "elevation": round((asin(z / |p|) - fov_down) / ((fov_up - fov_down) / (beams - 1)))
// clamped to [0, beams) -- exact for a sensor whose beams are evenly spaced over its vertical FoV
// (the synthetic world's), approximate otherwise; 0 = bottom beam. "auto": ring when the scan has
// one, else elevation.
// {"source": "auto", "beams": 32, "fov_up": 10.0, "fov_down": -30.0}
struct BeamBinning {
  std::string source = "auto";
  int64_t beams = 32;
  double fov_up = 10.0;
  double fov_down = -30.0;
  static BeamBinning read(config::ConfigObject obj);
};

// points [N, >=3] float32 (x, y, z ...); ring [N] integral or undefined. Returns [N] int64 beam
// bins in [0, beams) (ring values outside it are clamped).
at::Tensor beam_bins(const at::Tensor& points, const at::Tensor& ring, const BeamBinning& binning);
std::vector<std::string> beam_labels(const BeamBinning& binning);

// Planar distance to the ego sqrt(x^2 + y^2) binned by ascending edges e_0 < e_1 < ... < e_k:
// bin i = [e_i, e_{i+1}) for i < k, bin k = [e_k, inf); points nearer than e_0 get -1 (skipped).
struct DistanceBinning {
  std::vector<double> edges{0, 10, 20, 30, 40, 50};
  // Throws naming the key when edges are empty or not strictly ascending.
  static DistanceBinning read(config::ConfigObject obj);
};
at::Tensor distance_bins(const at::Tensor& points, const DistanceBinning& binning);
std::vector<std::string> distance_labels(const DistanceBinning& binning);

// {"beam": {BeamBinning}, "distance": {DistanceBinning}}: the bins of the CML loadings.
struct LoadingBinning {
  BeamBinning beam;
  DistanceBinning distance;
  static LoadingBinning read(config::ConfigObject obj);
};

// Gate mass per (bin, expert). Two normalisations are reported:
//   share(b, e) = sum_{i in b} g_ie / |b|           (the experts' mean gates in bin b; sums to 1 over e)
//   load(b, e)  = sum_{i in b} g_ie / sum_i g_ie    (where expert e's load falls; sums to 1 over b)
// load is what the paper's loading figures plot (the distribution of beams / distances / classes
// each expert takes); share says which expert dominates a bin.
class ExpertLoading {
 public:
  // quantity: "beam" | "distance" | "class" (the CSV's first column name and the chart's x label).
  ExpertLoading(std::string quantity, std::vector<std::string> bin_labels, std::vector<std::string> experts);

  // gates [N, E] floating (rows sum to 1), bins [N] integral; rows whose bin is outside
  // [0, num_bins) are skipped. Throws naming the argument on a shape mismatch.
  void add(const at::Tensor& gates, const at::Tensor& bins);
  // Adds the counts of another loading with the same bins and experts.
  void merge(const ExpertLoading& other);
  void reset();

  // Points then gate sums, flattened (for an all-reduce), and back.
  std::vector<double> flat() const;
  void set_flat(const std::vector<double>& values);

  const std::string& quantity() const { return quantity_; }
  const std::vector<std::string>& bin_labels() const { return labels_; }
  const std::vector<std::string>& experts() const { return experts_; }
  int64_t num_bins() const { return static_cast<int64_t>(labels_.size()); }
  int64_t num_experts() const { return static_cast<int64_t>(experts_.size()); }
  double points(int64_t bin) const { return points_[static_cast<size_t>(bin)]; }
  double total_points() const;
  double gate_sum(int64_t bin, int64_t expert) const;
  double share(int64_t bin, int64_t expert) const;  // NaN for an empty bin
  double load(int64_t bin, int64_t expert) const;   // NaN when the expert has no mass at all

  // quantity,label,points,share_<e>...,load_<e>... (one row per bin, "nan" for undefined values).
  std::string csv() const;
  void write_csv(const std::string& path) const;
  // Grouped bars of load per bin (top) and stacked shares per bin (bottom), one colour per expert
  // (range green, voxel red, point blue, as the paper; others from a fixed palette).
  void write_chart(const std::string& path, const std::string& title) const;

 private:
  std::string quantity_;
  std::vector<std::string> labels_;
  std::vector<std::string> experts_;
  std::vector<double> points_;
  std::vector<double> sums_;  // [bins * experts]
};

// Writes <dir>/<stem>.csv and <dir>/<stem>.png (folders created).
void write_loading(const ExpertLoading& loading, const std::string& dir, const std::string& stem,
                   const std::string& title);

}  // namespace limoe::stages::analysis

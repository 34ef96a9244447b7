// Voxel view: coordinates in voxel units, then ops::voxelize for the unique voxels.
#include "backbones/voxel_view.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "limoe/config/config.h"
#include "ops/hash/coord_hash.h"
#include "ops/scatter_reduce.h"
#include "ops/voxelize.h"

namespace limoe::backbones {

namespace {

// The voxel coordinates floor(metric / size) must fit the hash's signed field, and after each
// scan's minimum is removed they must still fit its non-negative half: refuse a batch whose
// extent does not, naming the config key, before any kernel sees it.
void check_voxel_extent(const at::Tensor& metric, const std::array<double, 3>& divide_by,
                        const VoxelViewOptions& options) {
  if (metric.size(0) == 0) return;
  const at::Tensor lo = std::get<0>(metric.min(0)).to(at::kDouble), hi = std::get<0>(metric.max(0)).to(at::kDouble);
  static const char* const kAxis[3][2] = {{"x", "m"}, {"y", "m"}, {"z", "m"}};
  static const char* const kCylAxis[3][2] = {{"rho", "m"}, {"phi", "degrees"}, {"z", "m"}};
  for (int a = 0; a < 3; ++a) {
    const double first = std::floor(lo[a].item<double>() / divide_by[a]);
    const double last = std::floor(hi[a].item<double>() / divide_by[a]);
    const bool fits = first >= static_cast<double>(ops::hash::kCoordMin) &&
                      last <= static_cast<double>(ops::hash::kCoordMax) &&
                      last - first <= static_cast<double>(ops::hash::kCoordMax);
    if (fits) continue;
    const auto& axis = options.type == "cubic" ? kAxis[a] : kCylAxis[a];
    std::ostringstream text;
    text << "voxel view: " << options.json_path << ".size: the points span " << axis[0] << " from "
         << lo[a].item<double>() << " to " << hi[a].item<double>() << " " << axis[1] << ", voxels "
         << first << " to " << last << " of size " << options.size[a]
         << "; the sparse hash holds voxel coordinates in [" << ops::hash::kCoordMin << ", "
         << ops::hash::kCoordMax << "] spanning at most " << ops::hash::kCoordMax
         << " voxels per axis: use a larger size";
    throw std::runtime_error(text.str());
  }
}

}  // namespace

VoxelViewOptions VoxelViewOptions::from_json(const nlohmann::json& j, const std::string& json_path) {
  config::ConfigObject c(j, json_path, "backbone config");
  VoxelViewOptions o;
  o.type = c.get<std::string>("type", o.type);
  auto size = c.get<std::vector<double>>("size", {o.size[0], o.size[1], o.size[2]});
  if (size.size() != 3) c.fail("size", "expected 3 numbers, got " + std::to_string(size.size()));
  o.size = {size[0], size[1], size[2]};
  o.feature = c.get<std::string>("feature", o.feature);
  o.quantize = c.get<std::string>("quantize", o.quantize);
  c.finish();
  o.json_path = json_path;
  o.validate(json_path);
  return o;
}

void VoxelViewOptions::validate(const std::string& json_path) const {
  if (type != "cubic" && type != "cylindrical")
    throw std::runtime_error("backbone config: " + json_path + ".type: expected \"cubic\" or " +
                             "\"cylindrical\", got \"" + type + "\"");
  if (feature != "mean" && feature != "first")
    throw std::runtime_error("backbone config: " + json_path + ".feature: expected \"mean\" or " +
                             "\"first\", got \"" + feature + "\"");
  if (quantize != "floor" && quantize != "round")
    throw std::runtime_error("backbone config: " + json_path + ".quantize: expected \"floor\" or " +
                             "\"round\", got \"" + quantize + "\"");
  for (double s : size)
    if (!(s > 0) || !std::isfinite(s))
      throw std::runtime_error("backbone config: " + json_path + ".size: every size must be > 0");
}

VoxelView compute_voxel_view(const at::Tensor& points, const at::Tensor& batch_index,
                             int64_t batch_size, int64_t in_channels,
                             const VoxelViewOptions& options) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3 && points.scalar_type() == at::kFloat,
              "voxel view: points must be [P, >=3] float32, got ", points.sizes(), " ",
              points.scalar_type());
  if (in_channels < 1 || in_channels > points.size(1)) {
    // json_path is "<backbone>.voxel": in_channels is the backbone's key.
    const std::string& path = options.json_path;
    const size_t dot = path.rfind('.');
    const std::string key = (dot == std::string::npos ? std::string("backbone") : path.substr(0, dot)) + ".in_channels";
    throw std::runtime_error(key + ": " + std::to_string(in_channels) + ", but the scans have " +
                             std::to_string(points.size(1)) + " columns (x, y, z, then features); expected 1 to " +
                             std::to_string(points.size(1)));
  }
  at::Tensor xyz = points.slice(1, 0, 3);
  at::Tensor metric;  // [P, 3] in the units `size` divides
  if (options.type == "cubic") {
    metric = xyz;
  } else {
    at::Tensor x = xyz.select(1, 0), y = xyz.select(1, 1), z = xyz.select(1, 2);
    at::Tensor rho = at::sqrt(x * x + y * y);
    at::Tensor phi = at::atan2(y, x) * (180.0 / M_PI);
    metric = at::stack({rho, phi, z}, 1);
  }
  metric = metric.contiguous();
  std::array<double, 3> divide_by = options.size;
  at::Tensor size = at::tensor({options.size[0], options.size[1], options.size[2]}).to(at::kFloat);
  if (options.quantize == "round") {
    // round(p / float32(s)) in float32, ties to even (torch.round); the integral result then goes
    // through the voxelizer with unit size, where floor(q / 1) = q exactly.
    metric = at::round(metric / size).contiguous();
    divide_by = {1.0, 1.0, 1.0};
  }
  check_voxel_extent(metric, divide_by, options);
  auto [raw_coords, inverse] = ops::voxelize(metric, batch_index, divide_by);
  // Per-scan minimum, so coordinates are >= 0 (the sparse ops pack non-negative keys) while the
  // grid stays aligned to the metric origin.
  at::Tensor c64 = raw_coords.to(at::kLong);
  at::Tensor vb = c64.select(1, 0);
  at::Tensor mins = at::zeros({batch_size, 3}, c64.options());
  // Voxels are sorted by batch: each scan is one contiguous run of rows.
  at::Tensor counts = at::bincount(vb, {}, batch_size).cpu();
  int64_t start = 0;
  for (int64_t b = 0; b < batch_size; ++b) {
    const int64_t n = counts[b].item<int64_t>();
    if (n > 0) mins[b].copy_(std::get<0>(c64.slice(0, start, start + n).slice(1, 1, 4).min(0)));
    start += n;
  }
  at::Tensor shift = mins.index_select(0, vb);
  VoxelView v;
  v.coords = at::cat({vb.unsqueeze(1), c64.slice(1, 1, 4) - shift}, 1).to(at::kInt).contiguous();
  v.inverse = inverse;
  const at::Tensor unit = options.quantize == "round" ? at::ones({3}, at::kFloat) : size;
  v.positions = (metric / unit - mins.index_select(0, batch_index).to(at::kFloat)).contiguous();
  const int64_t m = raw_coords.size(0);
  at::Tensor feats = points.slice(1, 0, in_channels).contiguous();
  if (options.feature == "mean") {
    v.feats = ops::scatter_reduce(feats, inverse, m, "mean");
  } else {
    // First point of each voxel: a stable sort by voxel keeps the points' order inside a voxel.
    at::Tensor order = std::get<1>(inverse.sort(/*stable=*/true, 0, false));
    at::Tensor sorted = inverse.index_select(0, order);
    at::Tensor head = at::ones_like(sorted, at::kBool);
    if (sorted.size(0) > 1) head.slice(0, 1).copy_(sorted.slice(0, 1) != sorted.slice(0, 0, -1));
    at::Tensor first = order.masked_select(head);
    v.feats = feats.index_select(0, first);
  }
  return v;
}

}  // namespace limoe::backbones

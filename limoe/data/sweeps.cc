// Multi-sweep merging: rigid compensation into the key frame and the time-lag channel.
#include "limoe/data/sweeps.h"

#include <ATen/ATen.h>

#include <cmath>
#include <stdexcept>

namespace limoe::data {

Mat4 sweep_to_key_transform(const Mat4& key_lidar_to_ego, const Mat4& key_ego_to_global,
                            const Mat4& sweep_lidar_to_ego, const Mat4& sweep_ego_to_global) {
  const Mat4 sweep_to_global = mat4_mul(sweep_ego_to_global, sweep_lidar_to_ego);
  const Mat4 global_to_key = mat4_mul(rigid_inverse(key_lidar_to_ego), rigid_inverse(key_ego_to_global));
  return mat4_mul(global_to_key, sweep_to_global);
}

at::Tensor transform_points(const at::Tensor& points, const Mat4& m) {
  if (!points.defined() || points.dim() != 2 || points.size(1) != 4 || points.scalar_type() != at::kFloat)
    throw std::invalid_argument("transform_points: points must be [N, 4] float32");
  // Double precision: global coordinates of a nuScenes log reach ~2 km, where float32 rounding is
  // ~0.1 mm per hop; the product is cast back once.
  const at::Tensor xyz = points.narrow(1, 0, 3).to(at::kDouble);
  const at::Tensor rot = at::tensor(std::vector<double>{m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]},
                                    at::kDouble).view({3, 3});
  const at::Tensor t = at::tensor(std::vector<double>{m[3], m[7], m[11]}, at::kDouble);
  at::Tensor out = points.clone();
  out.narrow(1, 0, 3).copy_(at::addmm(t.unsqueeze(0), xyz, rot.t()));
  return out;
}

MultiSweep merge_sweeps(const at::Tensor& key_points, const std::string& key_source,
                        const std::vector<SweepPart>& earlier) {
  auto check = [](const at::Tensor& p, const std::string& source) {
    if (!p.defined() || p.dim() != 2 || p.size(1) != 4 || p.scalar_type() != at::kFloat)
      throw std::runtime_error(source + ": sweep points must be [N, 4] float32");
  };
  check(key_points, key_source);
  MultiSweep m;
  m.key_points = key_points.size(0);
  m.sources.push_back(key_source);
  std::vector<at::Tensor> points{key_points}, lags{at::zeros({key_points.size(0)}, at::kFloat)};
  for (const SweepPart& part : earlier) {
    check(part.points, part.source);
    if (!std::isfinite(part.time_lag) || part.time_lag < 0)
      throw std::runtime_error(part.source + ": sweep time lag must be a finite number >= 0, got " +
                               std::to_string(part.time_lag));
    points.push_back(transform_points(part.points, part.sweep_to_key));
    lags.push_back(at::full({part.points.size(0)}, static_cast<float>(part.time_lag), at::kFloat));
    m.sources.push_back(part.source);
    ++m.sweeps_used;
  }
  m.points = at::cat(points);
  m.time_lag = at::cat(lags);
  return m;
}

}  // namespace limoe::data

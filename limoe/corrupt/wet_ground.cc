// Wet ground: reflectivity from the estimated laser power, Fresnel film, noise-floor removal.
#include "limoe/corrupt/wet_ground.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "limoe/corrupt/laser_model.h"

namespace limoe::corrupt {

WetGroundParams wet_ground_params(Benchmark benchmark, Severity severity) {
  static constexpr double kWater[kNumSeverities] = {0.0002, 0.0010, 0.0012};
  static constexpr double kFloorKitti[kNumSeverities] = {0.3, 0.3, 0.7};
  static constexpr double kFloorNuscenes[kNumSeverities] = {0.2, 0.3, 0.7};
  const int s = static_cast<int>(severity);
  WetGroundParams p;
  p.water_height = kWater[s];
  if (benchmark == Benchmark::kNuScenesC) {
    p.noise_floor = kFloorNuscenes[s];
    p.ground_classes = {"driveable_surface", "other_flat", "sidewalk"};
  } else {
    p.noise_floor = kFloorKitti[s];
    p.ground_classes = {"road", "parking", "sidewalk", "other-ground"};
  }
  return p;
}

TrackedScan wet_ground(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context) {
  (void)seed;  // the model is deterministic
  return wet_ground_with(scan, wet_ground_params(context.benchmark, severity), context);
}

TrackedScan wet_ground_with(const data::Scan& scan, const WetGroundParams& params, const CorruptionContext& context) {
  std::vector<float> p = detail::points_buffer(scan, "wet_ground");
  const std::vector<int64_t> labels = detail::labels_of(scan, true, "wet_ground");
  detail::ignore_index(context, "wet_ground");
  const size_t n = labels.size();
  std::vector<uint8_t> is_ground_class(static_cast<size_t>(context.label_map->num_classes() + 1), 0);
  for (const std::string& name : params.ground_classes)
    is_ground_class[static_cast<size_t>(context.label_map->class_index(name))] = 1;
  std::vector<size_t> ground, other;
  for (size_t i = 0; i < n; ++i) {
    const int64_t l = labels[i];
    const bool g = l >= 0 && l < static_cast<int64_t>(is_ground_class.size()) && is_ground_class[static_cast<size_t>(l)];
    (g ? ground : other).push_back(i);
  }
  std::vector<int64_t> source(n);
  if (static_cast<int64_t>(ground.size()) < params.min_ground_points) {
    for (size_t i = 0; i < n; ++i) source[i] = static_cast<int64_t>(i);
    return detail::assemble(scan, std::move(p), std::move(source), std::vector<uint8_t>(n, 0), context, "wet_ground");
  }
  const size_t g = ground.size();
  std::vector<double> dist(g), inten(g), theta(g);
  for (size_t k = 0; k < g; ++k) {
    const float* q = &p[ground[k] * 4];
    dist[k] = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2]);
    inten[k] = q[3];
    theta[k] = flat_earth_incidence(q[0], q[1], q[2]);
  }
  const double min_level = 5.0 / 255.0 * context.intensity_full_scale;
  const LaserEstimate est =
      estimate_laser_parameters(dist, inten, theta, params.power_factor, params.noise_floor, min_level);
  const double f = std::clamp(params.water_height / params.pavement_depth, 0.0, 1.0);

  std::vector<float> out;
  out.reserve(p.size());
  source.clear();
  for (size_t i : other) detail::keep_point(p, i, out, source);
  for (size_t k = 0; k < g; ++k) {
    const double c = std::cos(theta[k]);
    const double rho = inten[k] / c / est.relative_output[k];      // ground reflectivity
    const double t = water_transmittance(theta[k], std::clamp(rho, 0.05, 1.0));
    const double rho_wet = (1.0 - f) * rho + f * t / theta[k];     // Robo3D divides by θ in rad
    double value = std::clamp(est.relative_output[k] * c * rho_wet, 0.0, std::max(0.0, inten[k]));
    if (!std::isfinite(value)) value = 0.0;
    if (!(value > est.noise_threshold[k] * c)) continue;           // below the noise floor: gone
    const size_t i = ground[k];
    out.insert(out.end(), p.begin() + static_cast<std::ptrdiff_t>(i * 4), p.begin() + static_cast<std::ptrdiff_t>(i * 4 + 3));
    out.push_back(static_cast<float>(value));
    source.push_back(static_cast<int64_t>(i));
  }
  const size_t m = source.size();
  return detail::assemble(scan, std::move(out), std::move(source), std::vector<uint8_t>(m, 0), context, "wet_ground");
}

}  // namespace limoe::corrupt

// Snow: per-beam occlusion by flake disks, summed pulse echoes, strongest echo wins, noise floor.
#include "limoe/corrupt/snow.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "limoe/corrupt/laser_calibration.h"
#include "limoe/corrupt/laser_model.h"
#include "limoe/corrupt/random.h"
#include "limoe/corrupt/snow_particles.h"
#include "limoe/corrupt/constants.h"

namespace limoe::corrupt {
namespace {

constexpr double kBinsPerMetre = 10.0;  // 10 cm echo discretisation

double overlap_xi(double r) { return r <= 0.9 ? 0.0 : r >= 1.0 ? 1.0 : (r - 0.9) / 0.1; }

// Per-channel constants: the focal intensity correction of its laser and its saturation level.
struct Channel {
  double focal_slope = 0.0;
  double focal_offset = 0.0;
  double max_intensity = 255.0;
  int64_t pattern = 0;
  double focal_term(double d) const {
    const double u = 1.0 - d / 120.0;
    return focal_slope * std::fabs(focal_offset - u * u);
  }
};

struct Contributor {
  double range, ratio, strength;  // strength = C_A·P_0·β₀ of the echo
};

}  // namespace

SnowParams snow_params(Benchmark benchmark, Severity severity) {
  static constexpr double kRate[kNumSeverities] = {0.5, 1.0, 2.5};
  static constexpr double kVelocity[kNumSeverities] = {2.0, 1.6, 1.6};
  SnowParams p;
  p.snowfall_rate = kRate[static_cast<int>(severity)];
  p.terminal_velocity = kVelocity[static_cast<int>(severity)];
  if (benchmark == Benchmark::kNuScenesC)
    p.ground_classes = {"driveable_surface", "other_flat", "sidewalk"};
  else
    p.ground_classes = {"road", "parking", "sidewalk", "other-ground"};
  return p;
}

TrackedScan snow(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context) {
  return snow_with(scan, snow_params(context.benchmark, severity), seed, context);
}

TrackedScan snow_with(const data::Scan& scan, const SnowParams& params, uint64_t seed, const CorruptionContext& context) {
  std::vector<float> p = detail::points_buffer(scan, "snow");
  const std::vector<int64_t> labels = detail::labels_of(scan, true, "snow");
  detail::ignore_index(context, "snow");
  const std::vector<int64_t> rings = detail::rings_of(scan, context);
  const size_t n = labels.size();
  if (!(context.intensity_full_scale > 0.0)) throw std::invalid_argument("snow: intensity_full_scale must be > 0");
  const double to255 = 255.0 / context.intensity_full_scale;

  // Flake planes for this snowfall, one per channel in a per-scan shuffled order (Robo3D).
  const double rain = snowfall_to_rainfall_rate(params.snowfall_rate, params.terminal_velocity);
  const double occupancy = snow_occupancy(params.snowfall_rate, params.terminal_velocity);
  const auto patterns = particle_patterns(occupancy, rain, params.num_patterns, params.pattern_seed, params.domain_radius);
  Rng rng(seed);
  int64_t num_channels = 0;
  for (int64_t r : rings) num_channels = std::max(num_channels, r + 1);
  std::vector<int64_t> order(static_cast<size_t>(std::max<int64_t>(params.num_patterns, num_channels)));
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i) % params.num_patterns;
  rng.shuffle(order);

  // Channel constants; the laser of a ring is the calibration entry nearest its median elevation.
  std::vector<Channel> channels(static_cast<size_t>(num_channels));
  std::vector<std::vector<double>> elevations(static_cast<size_t>(num_channels));
  if (context.laser_calibration)
    for (size_t i = 0; i < n; ++i) {
      if (rings[i] < 0) continue;
      const float* q = &p[i * 4];
      const double rxy = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1]);
      elevations[static_cast<size_t>(rings[i])].push_back(std::atan2(q[2], rxy));
    }
  for (int64_t c = 0; c < num_channels; ++c) {
    Channel& ch = channels[static_cast<size_t>(c)];
    ch.pattern = order[static_cast<size_t>(c)];
    auto& e = elevations[static_cast<size_t>(c)];
    if (!context.laser_calibration || e.empty()) continue;
    std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(e.size() / 2), e.end());
    const LaserInfo& laser = context.laser_calibration->lasers[context.laser_calibration->nearest_by_elevation(e[e.size() / 2])];
    const double fd = laser.focal_distance * 100.0;
    ch.focal_slope = laser.focal_slope;
    ch.focal_offset = (1.0 - fd / 13100.0) * (1.0 - fd / 13100.0);  // Velodyne manual
    const int64_t id = laser.laser_id;
    ch.max_intensity = (id == 53 || id == 55 || id == 56 || id == 58) ? 230.0 : 255.0;
  }

  // Noise floor over distance, estimated from the ground returns (on the 0..255 scale).
  std::vector<uint8_t> is_ground_class(static_cast<size_t>(context.label_map->num_classes() + 1), 0);
  for (const std::string& name : params.ground_classes)
    is_ground_class[static_cast<size_t>(context.label_map->class_index(name))] = 1;
  std::vector<double> gd, gi, gt;
  for (size_t i = 0; i < n; ++i) {
    const int64_t l = labels[i];
    if (l < 0 || l >= static_cast<int64_t>(is_ground_class.size()) || !is_ground_class[static_cast<size_t>(l)]) continue;
    const float* q = &p[i * 4];
    gd.push_back(std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2]));
    gi.push_back(q[3] * to255);
    gt.push_back(flat_earth_incidence(q[0], q[1], q[2]));
  }
  bool use_floor = static_cast<int64_t>(gd.size()) >= params.min_ground_points;
  std::array<double, 3> floor_fit{0.0, 0.0, 0.0};
  if (use_floor) {
    const LaserEstimate est = estimate_laser_parameters(gd, gi, gt, params.power_factor, params.noise_floor, 5.0);
    std::vector<double> thr(gd.size());
    for (size_t k = 0; k < gd.size(); ++k) thr[k] = est.noise_threshold[k] * std::cos(gt[k]);
    floor_fit = fit_quadratic(gd, thr);
  }

  const double half = params.beam_divergence / 2.0;
  const double pulse = kSpeedOfLight * params.tau_h;  // echo length [m]
  std::vector<uint8_t> moved(n, 0), keep(n, 1);
  std::vector<Flake> hits;                                // flakes in the beam, nearer than the target
  std::vector<std::pair<double, double>> covered;         // occluded sub-intervals of the beam
  std::vector<Contributor> echo;
  std::vector<std::pair<double, double>> merged;
  std::vector<double> power;
  const double step_sin = std::sin(kPi / (kBinsPerMetre * kSpeedOfLight * params.tau_h));
  const double step_cos = std::cos(kPi / (kBinsPerMetre * kSpeedOfLight * params.tau_h));
  for (size_t i = 0; i < n; ++i) {
    float* q = &p[i * 4];
    const double d = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2]);
    const double intensity = q[3] * to255;
    const int64_t ring = rings[i];
    const bool has_floor_check = use_floor;
    const double floor_level = floor_fit[0] * d * d + floor_fit[1] * d + floor_fit[2];
    if (ring < 0 || ring >= num_channels || !(d > 0.0)) {
      if (has_floor_check && !(intensity > floor_level)) keep[i] = 0;
      continue;
    }
    const Channel& ch = channels[static_cast<size_t>(ring)];
    const ParticlePattern& pat = (*patterns)[static_cast<size_t>(ch.pattern)];
    double theta = std::atan2(double(q[1]), double(q[0]));
    if (theta < 0) theta += kTwoPi;
    hits.clear();
    pat.for_each_candidate(theta - half, theta + half, [&](const Flake& f) {
      if (!(f.range < d)) return;
      double delta = f.azimuth - theta;
      delta -= kTwoPi * std::floor((delta + kPi) / kTwoPi);
      if (std::fabs(delta) < f.half_width + half) hits.push_back(f);
    });
    double new_intensity = intensity;
    if (!hits.empty()) {
      std::sort(hits.begin(), hits.end(), [](const Flake& x, const Flake& y) {
        return x.range < y.range || (x.range == y.range && x.index() < y.index());
      });
      covered.clear();
      echo.clear();
      double flake_share = 0.0;
      const double flake_strength = 0.9 * ch.max_intensity;
      for (const Flake& h : hits) {
        double delta = h.azimuth - theta;
        delta -= kTwoPi * std::floor((delta + kPi) / kTwoPi);
        const double w = h.half_width;
        const double a = std::max(delta - w, -half), b = std::min(delta + w, half);
        if (!(b > a)) continue;
        // Length of [a, b] not yet claimed by nearer flakes.
        double free_len = b - a;
        for (const auto& c : covered) free_len -= std::max(0.0, std::min(b, c.second) - std::max(a, c.first));
        covered.push_back({a, b});
        // Keep `covered` disjoint: merge overlapping intervals.
        std::sort(covered.begin(), covered.end());
        merged.clear();
        for (const auto& c : covered) {
          if (!merged.empty() && c.first <= merged.back().second)
            merged.back().second = std::max(merged.back().second, c.second);
          else
            merged.push_back(c);
        }
        covered.swap(merged);
        if (free_len > 1e-15) {
          const double ratio = std::clamp(free_len / params.beam_divergence, 0.0, 1.0);
          echo.push_back({h.range, ratio, flake_strength});
          flake_share += ratio;
        }
      }
      if (!echo.empty()) {
        const double target_ratio = std::clamp(1.0 - flake_share, 0.0, 1.0);
        const double adjusted = std::clamp(intensity - 255.0 * ch.focal_term(d), 0.0, ch.max_intensity);
        echo.push_back({d, target_ratio, params.robo3d_target_power ? flake_strength : adjusted * d * d});
        // Sum the sin² pulses of all echoes on the 10 cm grid and take the strongest bin (the first one
        // on ties, as np.argmax). Echoes are sorted by range; echoes whose windows [r, r + cτ_h]
        // overlap are summed in one buffer, the sin² steps by an angle-addition recurrence.
        int64_t best_k = -1;
        double best = 0.0;
        for (size_t a = 0; a < echo.size();) {
          size_t b = a + 1;
          double reach = echo[a].range + pulse;
          while (b < echo.size() && echo[b].range <= reach) reach = std::max(reach, echo[b++].range + pulse);
          const int64_t kmin = static_cast<int64_t>(std::ceil(echo[a].range * kBinsPerMetre));
          const int64_t kmax = static_cast<int64_t>(std::floor(reach * kBinsPerMetre));
          power.assign(static_cast<size_t>(std::max<int64_t>(0, kmax - kmin + 1)), 0.0);
          for (size_t e = a; e < b; ++e) {
            const Contributor& c = echo[e];
            const double gain = c.strength * c.ratio * overlap_xi(c.range) / (c.range * c.range);
            if (!(gain > 0.0)) continue;
            const int64_t k0 = static_cast<int64_t>(std::ceil(c.range * kBinsPerMetre));
            const int64_t k1 = static_cast<int64_t>(std::floor((c.range + pulse) * kBinsPerMetre));
            double sn = std::sin(kPi * (k0 / kBinsPerMetre - c.range) / pulse);
            double cs = std::cos(kPi * (k0 / kBinsPerMetre - c.range) / pulse);
            for (int64_t k = k0; k <= k1; ++k) {
              power[static_cast<size_t>(k - kmin)] += gain * sn * sn;
              const double next = sn * step_cos + cs * step_sin;
              cs = cs * step_cos - sn * step_sin;
              sn = next;
            }
          }
          for (size_t k = 0; k < power.size(); ++k)
            if (power[k] > best) {
              best = power[k];
              best_k = kmin + static_cast<int64_t>(k);
            }
          a = b;
        }
        if (best_k < 0) {
          keep[i] = 0;  // no echo at all (everything within the 0.9 m blind zone): nothing returns
          continue;
        }
        const double d_max = best_k / kBinsPerMetre - pulse / 2.0;
        const double i_max = std::clamp(best + ch.max_intensity * ch.focal_term(d_max), 0.0, ch.max_intensity);
        new_intensity = std::floor(i_max);
        if (std::fabs(d_max - d) >= 2.0 / kBinsPerMetre) {
          // The flake's echo wins: the point moves to the flake and is no longer the object.
          const double scale = d_max / d;
          q[0] = static_cast<float>(q[0] * scale);
          q[1] = static_cast<float>(q[1] * scale);
          q[2] = static_cast<float>(q[2] * scale);
          moved[i] = 1;
        }
      }
    }
    q[3] = static_cast<float>(new_intensity / to255);
    if (!moved[i] && has_floor_check && !(new_intensity > floor_level)) keep[i] = 0;
  }

  std::vector<float> out;
  std::vector<int64_t> source;
  std::vector<uint8_t> out_moved;
  out.reserve(p.size());
  for (size_t i = 0; i < n; ++i) {
    if (!keep[i]) continue;
    detail::keep_point(p, i, out, source);
    out_moved.push_back(moved[i]);
  }
  return detail::assemble(scan, std::move(out), std::move(source), std::move(out_moved), context, "snow", &rings);
}

}  // namespace limoe::corrupt

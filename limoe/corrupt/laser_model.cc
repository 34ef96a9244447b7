// Laser/ground model: incidence, fits, noise floor and Fresnel transmittance.
#include "limoe/corrupt/laser_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace limoe::corrupt {

double flat_earth_incidence(double x, double y, double z) {
  const double r = std::sqrt(x * x + y * y + z * z);
  if (!(r > 0.0)) return 0.0;
  return std::acos(std::clamp(-z / r, -1.0, 1.0));
}

std::array<double, 2> fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = std::min(x.size(), y.size());
  if (n == 0) return {0.0, 0.0};
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= n;
  my /= n;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < n; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  if (!(sxx > 0.0)) return {0.0, my};
  const double a = sxy / sxx;
  return {a, my - a * mx};
}

std::array<double, 3> fit_quadratic(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = std::min(x.size(), y.size());
  if (n < 3) {
    const auto line = fit_line(x, y);
    return {0.0, line[0], line[1]};
  }
  // Normal equations on centred/scaled x for conditioning, then mapped back.
  double mx = 0;
  for (size_t i = 0; i < n; ++i) mx += x[i];
  mx /= n;
  double sx = 0;
  for (size_t i = 0; i < n; ++i) sx = std::max(sx, std::fabs(x[i] - mx));
  if (!(sx > 0.0)) {
    double my = 0;
    for (size_t i = 0; i < n; ++i) my += y[i];
    return {0.0, 0.0, my / n};
  }
  double s[5] = {0, 0, 0, 0, 0}, t[3] = {0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    const double u = (x[i] - mx) / sx;
    double p = 1.0;
    for (int k = 0; k < 5; ++k) {
      s[k] += p;
      if (k < 3) t[k] += p * y[i];
      p *= u;
    }
  }
  // Solve [[s0 s1 s2][s1 s2 s3][s2 s3 s4]] · [e0 e1 e2] = t (e: coefficients of 1, u, u²).
  double a[3][4] = {{s[0], s[1], s[2], t[0]}, {s[1], s[2], s[3], t[1]}, {s[2], s[3], s[4], t[2]}};
  for (int c = 0; c < 3; ++c) {
    int piv = c;
    for (int r = c + 1; r < 3; ++r)
      if (std::fabs(a[r][c]) > std::fabs(a[piv][c])) piv = r;
    if (std::fabs(a[piv][c]) < 1e-12 * std::max(1.0, s[0])) {
      const auto line = fit_line(x, y);
      return {0.0, line[0], line[1]};
    }
    for (int k = 0; k < 4; ++k) std::swap(a[c][k], a[piv][k]);
    for (int r = 0; r < 3; ++r) {
      if (r == c) continue;
      const double f = a[r][c] / a[c][c];
      for (int k = c; k < 4; ++k) a[r][k] -= f * a[c][k];
    }
  }
  const double e0 = a[0][3] / a[0][0], e1 = a[1][3] / a[1][1], e2 = a[2][3] / a[2][2];
  // y = e0 + e1 (x - mx)/sx + e2 (x - mx)²/sx²
  const double c0 = e2 / (sx * sx);
  const double c1 = e1 / sx - 2.0 * e2 * mx / (sx * sx);
  const double c2 = e0 - e1 * mx / sx + e2 * mx * mx / (sx * sx);
  return {c0, c1, c2};
}

LaserEstimate estimate_laser_parameters(const std::vector<double>& distance, const std::vector<double>& intensity,
                                        const std::vector<double>& incidence, double power_factor,
                                        double noise_floor, double min_level) {
  const size_t g = distance.size();
  std::vector<double> normalised(g);
  for (size_t i = 0; i < g; ++i) normalised[i] = intensity[i] / std::cos(incidence[i]);
  const auto trend = fit_line(distance, normalised);

  constexpr int kBins = 50;
  constexpr double kLo = 10.0, kHi = 70.0;
  std::vector<double> minimum(kBins, std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < g; ++i) {
    if (!(distance[i] >= kLo && distance[i] <= kHi) || !(normalised[i] > min_level)) continue;
    const int b = std::min(kBins - 1, static_cast<int>((distance[i] - kLo) / (kHi - kLo) * kBins));
    minimum[static_cast<size_t>(b)] = std::min(minimum[static_cast<size_t>(b)], normalised[i]);
  }
  std::vector<double> bx, by;
  for (int b = 0; b < kBins; ++b) {
    if (!std::isfinite(minimum[static_cast<size_t>(b)])) continue;
    bx.push_back(kLo + (b + 0.5) * (kHi - kLo) / kBins);
    by.push_back(minimum[static_cast<size_t>(b)]);
  }
  const auto floor_line = bx.size() > 3 ? fit_line(bx, by) : trend;

  LaserEstimate out;
  out.relative_output.resize(g);
  out.noise_threshold.resize(g);
  for (size_t i = 0; i < g; ++i) {
    out.relative_output[i] = power_factor * (trend[0] * distance[i] + trend[1]);
    out.noise_threshold[i] = noise_floor * (floor_line[0] * distance[i] + floor_line[1]);
  }
  return out;
}

namespace {

struct Fresnel {
  double rs, ts, rp, tp, out_angle;
};

// Power (not amplitude) reflection/transmission coefficients at an n1 -> n2 interface.
Fresnel fresnel_power(double in_angle, double n1, double n2) {
  const double out = std::asin(std::clamp(std::sin(in_angle) * n1 / n2, -1.0, 1.0));
  const double ci = std::cos(in_angle), co = std::cos(out);
  const double ratio = ci * n1 / n2 / co;  // power fraction carried by the transmitted wave
  const double rs = (n1 * ci - n2 * co) / (n1 * ci + n2 * co);
  const double ts = 2 * n1 * ci / (n1 * ci + n2 * co);
  const double rp = (n2 * ci - n1 * co) / (n2 * ci + n1 * co);
  const double tp = 2 * n1 * ci / (n2 * ci + n1 * co);
  return {rs * rs, ts * ts / ratio, rp * rp, tp * tp / ratio, out};
}

}  // namespace

double water_transmittance(double incidence, double rho, double n_air, double n_water) {
  const Fresnel in = fresnel_power(incidence, n_air, n_water);
  const Fresnel back = fresnel_power(in.out_angle, n_water, n_air);
  // Geometric series of reflections between ground and the water surface.
  const double ts = in.ts * rho * back.ts / (1.0 - rho * back.rs);
  const double tp = in.tp * rho * back.tp / (1.0 - rho * back.rp);
  return std::max(ts, tp);
}

}  // namespace limoe::corrupt

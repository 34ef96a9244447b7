// Fog integral tables: Simpson integration of the soft-target response and its running maximum.
#include "limoe/corrupt/fog_tables.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <stdexcept>

#include "limoe/corrupt/constants.h"

namespace limoe::corrupt {
namespace {

// Composite Simpson of f over [a, b] with an even number of intervals.
template <typename F>
double simpson(const F& f, double a, double b, int intervals) {
  if (!(b > a)) return 0.0;
  if (intervals % 2) ++intervals;
  const double h = (b - a) / intervals;
  double sum = f(a) + f(b);
  for (int i = 1; i < intervals; ++i) sum += f(a + i * h) * (i % 2 ? 4.0 : 2.0);
  return sum * h / 3.0;
}

}  // namespace

size_t FogTable::index(double r) const {
  if (distance.empty()) throw std::logic_error("FogTable: empty table");
  const double k = std::round(std::max(0.0, r) / step);
  return static_cast<size_t>(std::min(k, static_cast<double>(distance.size() - 1)));
}

double fog_soft_integral(double range, double alpha, const FogModel& model) {
  // Substituting s = R - ct/2 (the range of the scattering fog volume), dt = (2/c) ds and the
  // pulse window t in [0, 2τ_h] becomes s in [R - cτ_h, R]. ξ(s) = 0 for s <= r_1 removes the
  // rest (Robo3D's inverse_square_modified cut-off is the same bound).
  const double width = kSpeedOfLight * model.tau_h;
  const double lo = std::max(range - width, model.r_1);
  const double hi = range;
  if (!(hi > lo)) return 0.0;
  const auto integrand = [&](double s) {
    const double xi = s <= model.r_1 ? 0.0 : s >= model.r_2 ? 1.0 : (s - model.r_1) / (model.r_2 - model.r_1);
    const double pulse = std::sin(kPi * (range - s) / width);
    return pulse * pulse * std::exp(-2.0 * alpha * s) * xi / (s * s);
  };
  // Split at the kinks of ξ so Simpson sees smooth pieces.
  double total = 0.0;
  double a = lo;
  for (double kink : {model.r_2, hi}) {
    const double b = std::min(kink, hi);
    if (b > a) {
      total += simpson(integrand, a, b, std::max(16, static_cast<int>(std::ceil((b - a) / 0.01))));
      a = b;
    }
  }
  return total * 2.0 / kSpeedOfLight;
}

FogTable compute_fog_table(double alpha, const FogModel& model) {
  if (!(alpha >= 0.0) || !(model.step > 0.0) || !(model.r_max > 0.0) || model.num_candidates < 2)
    throw std::invalid_argument("compute_fog_table: need alpha >= 0, step > 0, r_max > 0, num_candidates >= 2");
  FogTable table;
  table.alpha = alpha;
  table.step = model.step;
  const int64_t entries = static_cast<int64_t>(std::llround(model.r_max / model.step)) + 1;
  table.distance.resize(static_cast<size_t>(entries));
  table.integral.resize(static_cast<size_t>(entries));
  // Candidates R_j = j · r_max / (n - 1) (Robo3D's linspace), evaluated once each.
  const int64_t n = model.num_candidates;
  const double dr = model.r_max / static_cast<double>(n - 1);
  std::vector<double> value(static_cast<size_t>(n));
  for (int64_t j = 0; j < n; ++j) value[static_cast<size_t>(j)] = fog_soft_integral(j * dr, alpha, model);
  // Running argmax over candidates R_j <= r_0 (first maximum wins, as np.argmax).
  int64_t j = 0, best = 0;
  for (int64_t k = 0; k < entries; ++k) {
    const double r0 = k * model.step;
    while (j < n && j * dr <= r0 + 1e-9) {
      if (value[static_cast<size_t>(j)] > value[static_cast<size_t>(best)]) best = j;
      ++j;
    }
    table.distance[static_cast<size_t>(k)] = best * dr;
    table.integral[static_cast<size_t>(k)] = value[static_cast<size_t>(best)];
  }
  return table;
}

std::shared_ptr<const FogTable> fog_table(double alpha) {
  static std::mutex mutex;
  static std::map<double, std::shared_ptr<const FogTable>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(alpha);
  if (it != cache.end()) return it->second;
  auto table = std::make_shared<const FogTable>(compute_fog_table(alpha));
  cache.emplace(alpha, table);
  return table;
}

}  // namespace limoe::corrupt

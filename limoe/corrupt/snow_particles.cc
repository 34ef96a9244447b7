// Dart-thrown Gunn–Marshall snowflake planes with a uniform-grid overlap test.
#include "limoe/corrupt/snow_particles.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <stdexcept>
#include <tuple>

#include "limoe/corrupt/random.h"
#include "limoe/corrupt/constants.h"

namespace limoe::corrupt {
namespace {

constexpr double kMaxDiameterMm = 20.0;
constexpr double kCell = 0.02;  // >= the largest possible disk diameter, so 3x3 cells suffice

uint64_t cell_key(int64_t cx, int64_t cy) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(cx)) << 32) | static_cast<uint32_t>(cy);
}

// Open-addressing map cell -> head of the cell's particle list (1-based, 0 = empty). Much faster
// than std::unordered_map for the millions of dart throws a snowy scan needs; grows at 50 % load.
class CellTable {
 public:
  explicit CellTable(size_t expected) {
    size_t cap = 1024;
    while (cap < 2 * expected) cap *= 2;
    keys_.assign(cap, kEmpty);
    values_.assign(cap, 0);
  }
  uint32_t find(uint64_t key) const {
    for (size_t i = slot(key);; i = (i + 1) & (keys_.size() - 1)) {
      if (keys_[i] == key) return values_[i];
      if (keys_[i] == kEmpty) return 0;
    }
  }
  uint32_t& at(uint64_t key) {
    if (2 * (size_ + 1) > keys_.size()) grow();
    size_t i = slot(key);
    for (; keys_[i] != key; i = (i + 1) & (keys_.size() - 1)) {
      if (keys_[i] == kEmpty) {
        keys_[i] = key;
        ++size_;
        break;
      }
    }
    return values_[i];
  }

 private:
  static constexpr uint64_t kEmpty = ~0ull;
  size_t slot(uint64_t key) const {
    uint64_t h = key * 0x9E3779B97F4A7C15ull;
    return static_cast<size_t>(h >> 20) & (keys_.size() - 1);
  }
  void grow() {
    std::vector<uint64_t> keys;
    std::vector<uint32_t> values;
    keys.swap(keys_);
    values.swap(values_);
    keys_.assign(keys.size() * 2, kEmpty);
    values_.assign(keys.size() * 2, 0);
    size_ = 0;
    for (size_t i = 0; i < keys.size(); ++i)
      if (keys[i] != kEmpty) at(keys[i]) = values[i];
  }
  std::vector<uint64_t> keys_;
  std::vector<uint32_t> values_;
  size_t size_ = 0;
};

}  // namespace

double snowfall_to_rainfall_rate(double snowfall_rate, double terminal_velocity, double density, double diameter) {
  const double q = snowfall_rate / (487.0 * density * diameter * terminal_velocity);
  return std::sqrt(q * q * q);
}

double snow_occupancy(double snowfall_rate, double terminal_velocity, double density) {
  return snowfall_rate / (3.6e6 * density * terminal_velocity);
}

double gunn_marshall_rate(double precipitation_rate) { return 25.5 * std::pow(precipitation_rate, -0.48); }

std::vector<Flake> ParticlePattern::flakes() const {
  std::vector<Flake> out(count);
  std::vector<uint8_t> have(count, 0);
  for (const Flake& f : items) {
    const uint32_t i = f.index();
    if (!have[i]) {
      out[i] = f;
      out[i].id = i;
      have[i] = 1;
    }
  }
  return out;
}

ParticlePattern sample_particle_pattern(double occupancy, double rain_rate, double domain_radius, uint64_t seed) {
  if (!(occupancy > 0.0 && occupancy < 0.5) || !(rain_rate > 0.0) || !(domain_radius > 0.0))
    throw std::invalid_argument("sample_particle_pattern: need 0 < occupancy < 0.5, rain_rate > 0, radius > 0");
  Rng rng(seed);
  const double mean_diameter_mm = 10.0 / gunn_marshall_rate(rain_rate);  // 1/Λ in cm -> mm
  const double target_area = occupancy * kPi * domain_radius * domain_radius;
  std::vector<double> xs, ys, rs;
  // Mean disk area is π/6·E[D²] = π/3·(mean D)² for an exponential D cut in a random plane.
  const size_t expected =
      static_cast<size_t>(target_area / (kPi / 3.0 * mean_diameter_mm * mean_diameter_mm * 1e-6)) + 16;
  CellTable head(expected);     // cell -> first particle + 1
  std::vector<uint32_t> next;   // particle -> next in the same cell + 1
  xs.reserve(expected);
  ys.reserve(expected);
  rs.reserve(expected);
  next.reserve(expected);
  double area = 0.0;
  while (area < target_area) {
    const double length = std::sqrt(rng.uniform(0.0, domain_radius * domain_radius));
    const double angle = rng.uniform(0.0, 2.0) * kPi;
    const double x = length * std::cos(angle), y = length * std::sin(angle);
    double d = kMaxDiameterMm + 1.0;
    while (d > kMaxDiameterMm) d = rng.exponential(mean_diameter_mm);
    d /= 1000.0;
    const double h = rng.uniform(-d / 2.0, d / 2.0);
    const double r = std::sqrt(std::max(0.0, d * d / 4.0 - h * h));
    if (x * x + y * y <= r * r) continue;  // the disk would cover the sensor
    const int64_t cx = static_cast<int64_t>(std::floor(x / kCell)), cy = static_cast<int64_t>(std::floor(y / kCell));
    bool overlap = false;
    for (int64_t dx = -1; dx <= 1 && !overlap; ++dx)
      for (int64_t dy = -1; dy <= 1 && !overlap; ++dy) {
        for (uint32_t k = head.find(cell_key(cx + dx, cy + dy)); k != 0 && !overlap; k = next[k - 1]) {
          const double ex = xs[k - 1] - x, ey = ys[k - 1] - y, er = rs[k - 1] + r;
          overlap = ex * ex + ey * ey <= er * er;
        }
      }
    if (overlap) continue;
    xs.push_back(x);
    ys.push_back(y);
    rs.push_back(r);
    uint32_t& slot = head.at(cell_key(cx, cy));
    next.push_back(slot);
    slot = static_cast<uint32_t>(xs.size());
    area += kPi * r * r;
  }

  ParticlePattern pat;
  pat.occupied_area = area;
  pat.domain_radius = domain_radius;
  const size_t n = xs.size();
  pat.count = n;
  constexpr int64_t kBins = ParticlePattern::kBins;
  const double bw = kTwoPi / kBins;
  const auto wrap = [](int64_t b) { return static_cast<size_t>(((b % kBins) + kBins) % kBins); };
  std::vector<uint32_t> count(kBins + 1, 0);
  std::vector<Flake> flake(n);
  std::vector<std::pair<int64_t, int64_t>> span(n);
  for (size_t i = 0; i < n; ++i) {
    const double rho = std::sqrt(xs[i] * xs[i] + ys[i] * ys[i]);
    double phi = std::atan2(ys[i], xs[i]);
    if (phi < 0) phi += kTwoPi;
    const double w = std::asin(std::min(1.0, rs[i] / rho));
    const int64_t b0 = static_cast<int64_t>(std::floor((phi - w) / bw));
    const int64_t b1 = std::min(static_cast<int64_t>(std::floor((phi + w) / bw)), b0 + kBins - 1);
    span[i] = {b0, b1};
    flake[i] = {static_cast<float>(rho), static_cast<float>(phi), static_cast<float>(w),
                static_cast<uint32_t>(i) | (b1 > b0 ? Flake::kMultiBin : 0u)};
    for (int64_t b = b0; b <= b1; ++b) ++count[wrap(b) + 1];
  }
  for (int64_t b = 0; b < kBins; ++b) count[static_cast<size_t>(b) + 1] += count[static_cast<size_t>(b)];
  pat.bin_start = count;
  pat.items.resize(count.back());
  std::vector<uint32_t> fill(count.begin(), count.end() - 1);
  for (size_t i = 0; i < n; ++i)
    for (int64_t b = span[i].first; b <= span[i].second; ++b) pat.items[fill[wrap(b)]++] = flake[i];
  return pat;
}

std::shared_ptr<const std::vector<ParticlePattern>> particle_patterns(double occupancy, double rain_rate,
                                                                      int64_t count, uint64_t seed,
                                                                      double domain_radius) {
  using Key = std::tuple<double, double, int64_t, uint64_t, double>;
  static std::mutex mutex;
  static std::map<Key, std::shared_ptr<const std::vector<ParticlePattern>>> cache;
  const Key key{occupancy, rain_rate, count, seed, domain_radius};
  {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
  if (count < 1) throw std::invalid_argument("particle_patterns: count must be >= 1");
  auto patterns = std::make_shared<std::vector<ParticlePattern>>(static_cast<size_t>(count));
  at::parallel_for(0, count, 1, [&](int64_t begin, int64_t end) {
    for (int64_t k = begin; k < end; ++k)
      (*patterns)[static_cast<size_t>(k)] =
          sample_particle_pattern(occupancy, rain_rate, domain_radius, mix_seed(seed, static_cast<uint64_t>(k) + 1));
  });
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(key);  // another thread may have built it meanwhile; keep the first
  if (it != cache.end()) return it->second;
  cache.emplace(key, patterns);
  return patterns;
}

}  // namespace limoe::corrupt

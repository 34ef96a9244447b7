// Crosstalk: int(p·N) points without replacement, N(0,1)·3 on every feature, label -> ignore.
#include "limoe/corrupt/crosstalk.h"

#include <stdexcept>

#include "limoe/corrupt/random.h"

namespace limoe::corrupt {

CrosstalkParams crosstalk_params(Benchmark benchmark, Severity severity) {
  const int s = static_cast<int>(severity);
  if (benchmark == Benchmark::kNuScenesC) {
    static constexpr double kFraction[kNumSeverities] = {0.03, 0.04, 0.05};
    return CrosstalkParams{kFraction[s], 3.0};
  }
  static constexpr double kFraction[kNumSeverities] = {0.006, 0.008, 0.010};
  return CrosstalkParams{kFraction[s], 3.0};
}

TrackedScan crosstalk(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context) {
  return crosstalk_with(scan, crosstalk_params(context.benchmark, severity), seed, context);
}

TrackedScan crosstalk_with(const data::Scan& scan, const CrosstalkParams& params, uint64_t seed,
                           const CorruptionContext& context) {
  if (!(params.fraction >= 0.0 && params.fraction <= 1.0))
    throw std::invalid_argument("crosstalk: fraction must be in [0, 1], got " + std::to_string(params.fraction));
  std::vector<float> p = detail::points_buffer(scan, "crosstalk");
  const int64_t n = static_cast<int64_t>(p.size() / 4);
  // int() of the product as in Robo3D; the tiny epsilon keeps e.g. 0.01·1000 from becoming 9.
  const int64_t count = static_cast<int64_t>(params.fraction * static_cast<double>(n) + 1e-9);
  Rng rng(seed);
  std::vector<uint8_t> moved(static_cast<size_t>(n), 0);
  for (int64_t i : rng.sample_without_replacement(n, count)) {
    for (int f = 0; f < 4; ++f) {
      float& v = p[static_cast<size_t>(i * 4 + f)];
      v = static_cast<float>(static_cast<double>(v) + rng.normal() * params.noise_scale);
    }
    moved[static_cast<size_t>(i)] = 1;
  }
  std::vector<int64_t> source(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) source[static_cast<size_t>(i)] = i;
  return detail::assemble(scan, std::move(p), std::move(source), std::move(moved), context, "crosstalk");
}

}  // namespace limoe::corrupt

// Beam missing: drop every point whose ring is among N beam ids drawn with replacement.
#include "limoe/corrupt/beam_missing.h"

#include <stdexcept>

#include "limoe/corrupt/random.h"

namespace limoe::corrupt {

BeamMissingParams beam_missing_params(Benchmark benchmark, Severity severity) {
  const int s = static_cast<int>(severity);
  if (benchmark == Benchmark::kNuScenesC) {
    static constexpr int64_t kDraws[kNumSeverities] = {8, 16, 24};
    return BeamMissingParams{kDraws[s], 2, 28};
  }
  static constexpr int64_t kDraws[kNumSeverities] = {16, 32, 48};
  return BeamMissingParams{kDraws[s], 4, 58};
}

std::vector<int64_t> beam_missing_draws(const BeamMissingParams& params, uint64_t seed) {
  if (params.num_draws < 0 || params.last_beam < params.first_beam)
    throw std::invalid_argument("beam_missing: need num_draws >= 0 and first_beam <= last_beam");
  Rng rng(seed);
  std::vector<int64_t> draws(static_cast<size_t>(params.num_draws));
  for (auto& d : draws) d = rng.integer(params.first_beam, params.last_beam);
  return draws;
}

TrackedScan beam_missing(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context) {
  return beam_missing_with(scan, beam_missing_params(context.benchmark, severity), seed, context);
}

TrackedScan beam_missing_with(const data::Scan& scan, const BeamMissingParams& params, uint64_t seed,
                              const CorruptionContext& context) {
  const std::vector<float> p = detail::points_buffer(scan, "beam_missing");
  const std::vector<int64_t> rings = detail::rings_of(scan, context);
  const std::vector<uint8_t> drop = detail::beam_mask(beam_missing_draws(params, seed));
  std::vector<float> out;
  std::vector<int64_t> source;
  out.reserve(p.size());
  source.reserve(rings.size());
  for (size_t i = 0; i < rings.size(); ++i)
    if (!detail::in_beam_mask(drop, rings[i])) detail::keep_point(p, i, out, source);
  const size_t m = source.size();
  return detail::assemble(scan, std::move(out), std::move(source), std::vector<uint8_t>(m, 0), context,
                          "beam_missing", &rings);
}

}  // namespace limoe::corrupt

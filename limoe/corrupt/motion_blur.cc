// Motion blur: global shift + clipped Gaussian jitter.
#include "limoe/corrupt/motion_blur.h"

#include <algorithm>

#include "limoe/corrupt/random.h"

namespace limoe::corrupt {

MotionBlurParams motion_blur_params(Benchmark benchmark, Severity severity) {
  // Both benchmarks share the values: SemanticKITTI-C states all three, nuScenes-C only "light"
  // (0.20); its moderate/heavy are our choice (see the header).
  static constexpr double kStd[kNumSeverities] = {0.20, 0.25, 0.30};
  (void)benchmark;
  return MotionBlurParams{kStd[static_cast<int>(severity)]};
}

TrackedScan motion_blur(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context) {
  return motion_blur_with(scan, motion_blur_params(context.benchmark, severity), seed, context);
}

TrackedScan motion_blur_with(const data::Scan& scan, const MotionBlurParams& params, uint64_t seed,
                             const CorruptionContext& context) {
  std::vector<float> p = detail::points_buffer(scan, "motion_blur");
  const size_t n = p.size() / 4;
  const double s = params.trans_std;
  Rng rng(seed);
  const double t[3] = {rng.normal(0.0, s), rng.normal(0.0, s), rng.normal(0.0, s)};
  const double jitter_std[3] = {0.1 * s, 0.1 * s, 0.05 * s};
  const double clip = 3.0 * s;
  // Robo3D draws all x jitters, then all y, then all z; we keep that order per axis.
  for (int axis = 0; axis < 3; ++axis) {
    for (size_t i = 0; i < n; ++i) {
      const double j = std::clamp(rng.normal(0.0, jitter_std[axis]), -clip, clip);
      p[i * 4 + axis] = static_cast<float>(static_cast<double>(p[i * 4 + axis]) + t[axis] + j);
    }
  }
  std::vector<int64_t> source(n);
  for (size_t i = 0; i < n; ++i) source[i] = static_cast<int64_t>(i);
  return detail::assemble(scan, std::move(p), std::move(source), std::vector<uint8_t>(n, 0), context, "motion_blur");
}

}  // namespace limoe::corrupt

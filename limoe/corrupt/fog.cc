// Fog: hard attenuation + table-driven soft-target return.
#include "limoe/corrupt/fog.h"

#include <cmath>
#include <stdexcept>

#include "limoe/corrupt/fog_tables.h"
#include "limoe/corrupt/random.h"

namespace limoe::corrupt {

FogParams fog_params(Benchmark benchmark, Severity severity) {
  static constexpr double kBeta[kNumSeverities] = {0.008, 0.05, 0.2};
  FogParams p;
  p.beta = kBeta[static_cast<int>(severity)];
  p.round_hard_step = benchmark == Benchmark::kNuScenesC;
  return p;
}

TrackedScan fog(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context) {
  return fog_with(scan, fog_params(context.benchmark, severity), seed, context);
}

TrackedScan fog_with(const data::Scan& scan, const FogParams& params, uint64_t seed, const CorruptionContext& context,
                     double* alpha_used) {
  if (params.alphas.empty()) throw std::invalid_argument("fog: alphas must not be empty");
  if (!(params.beta > 0.0) || !(params.gamma > 0.0)) throw std::invalid_argument("fog: beta and gamma must be > 0");
  std::vector<float> p = detail::points_buffer(scan, "fog");
  const size_t n = p.size() / 4;
  Rng rng(seed);
  const double alpha = params.alphas[rng.below(params.alphas.size())];
  if (alpha_used) *alpha_used = alpha;
  const std::shared_ptr<const FogTable> table = fog_table(alpha);
  const double beta_ratio = params.beta / (params.gamma / M_PI);
  std::vector<uint8_t> moved(n, 0);
  for (size_t i = 0; i < n; ++i) {
    float* q = &p[i * 4];
    const double r = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2]);
    const double i_orig = q[3];
    double i_hard = std::exp(-2.0 * alpha * r) * i_orig;
    if (params.round_hard_step) i_hard = std::nearbyint(i_hard);  // numpy rounds half to even too
    const size_t k = table->index(r);
    const double i_fog = table->integral[k] * i_orig * r * r * beta_ratio;
    if (i_fog > i_hard) {
      double scale = r > 0.0 ? table->distance[k] / r : 0.0;
      if (params.noise > 0.0) {
        // Robo3D variant v1. The draw can come close to 0 for r < noise; we keep its magnitude
        // >= 0.1 m so a point cannot be thrown kilometres away (documented deviation).
        double d = rng.uniform(r - params.noise, r + params.noise);
        if (std::fabs(d) < 0.1) d = d < 0.0 ? -0.1 : 0.1;
        scale *= r / d;
      }
      q[0] = static_cast<float>(q[0] * scale);
      q[1] = static_cast<float>(q[1] * scale);
      q[2] = static_cast<float>(q[2] * scale);
      q[3] = static_cast<float>(i_fog);
      moved[i] = 1;
    } else {
      q[3] = static_cast<float>(i_hard);
    }
  }
  std::vector<int64_t> source(n);
  for (size_t i = 0; i < n; ++i) source[i] = static_cast<int64_t>(i);
  return detail::assemble(scan, std::move(p), std::move(source), std::move(moved), context, "fog");
}

}  // namespace limoe::corrupt

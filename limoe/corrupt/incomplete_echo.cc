// Incomplete echo: per vehicle class, delete int(ratio·count) random points of that class.
#include "limoe/corrupt/incomplete_echo.h"

#include <stdexcept>

#include "limoe/corrupt/random.h"

namespace limoe::corrupt {

IncompleteEchoParams incomplete_echo_params(Benchmark benchmark, Severity severity) {
  static constexpr double kRatio[kNumSeverities] = {0.75, 0.85, 0.95};
  IncompleteEchoParams p;
  p.drop_ratio = kRatio[static_cast<int>(severity)];
  if (benchmark == Benchmark::kNuScenesC)
    p.classes = {"bicycle", "bus", "car", "construction_vehicle", "motorcycle", "trailer", "truck"};
  else
    p.classes = {"car", "bicycle", "motorcycle", "truck", "other-vehicle"};
  return p;
}

TrackedScan incomplete_echo(const data::Scan& scan, Severity severity, uint64_t seed,
                            const CorruptionContext& context) {
  return incomplete_echo_with(scan, incomplete_echo_params(context.benchmark, severity), seed, context);
}

TrackedScan incomplete_echo_with(const data::Scan& scan, const IncompleteEchoParams& params, uint64_t seed,
                                 const CorruptionContext& context) {
  if (!(params.drop_ratio >= 0.0 && params.drop_ratio <= 1.0))
    throw std::invalid_argument("incomplete_echo: drop_ratio must be in [0, 1]");
  const std::vector<float> p = detail::points_buffer(scan, "incomplete_echo");
  const std::vector<int64_t> labels = detail::labels_of(scan, true, "incomplete_echo");
  detail::ignore_index(context, "incomplete_echo");  // throws when the label map is missing
  const size_t n = labels.size();
  std::vector<uint8_t> drop(n, 0);
  Rng rng(seed);
  for (const std::string& name : params.classes) {
    const int64_t cls = context.label_map->class_index(name);
    std::vector<int64_t> members;
    for (size_t i = 0; i < n; ++i)
      if (labels[i] == cls) members.push_back(static_cast<int64_t>(i));
    const int64_t count = static_cast<int64_t>(members.size());
    if (count <= params.min_points) continue;
    const int64_t k = static_cast<int64_t>(params.drop_ratio * static_cast<double>(count) + 1e-9);
    for (int64_t j : rng.sample_without_replacement(count, k)) drop[static_cast<size_t>(members[static_cast<size_t>(j)])] = 1;
  }
  std::vector<float> out;
  std::vector<int64_t> source;
  for (size_t i = 0; i < n; ++i)
    if (!drop[i]) detail::keep_point(p, i, out, source);
  const size_t m = source.size();
  return detail::assemble(scan, std::move(out), std::move(source), std::vector<uint8_t>(m, 0), context,
                          "incomplete_echo");
}

}  // namespace limoe::corrupt

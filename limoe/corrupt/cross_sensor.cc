// Cross-sensor: fixed beam lists (literal, as docs/formats.md asks) and scan[::2].
#include "limoe/corrupt/cross_sensor.h"

namespace limoe::corrupt {

const std::vector<int64_t>& cross_sensor_beams(Benchmark benchmark, Severity severity) {
  // 64-beam lists: np.arange(1,64,4), np.arange(1,64,2), np.arange(1,64,1.33).astype(int).
  static const std::vector<int64_t> k64_16 = {1, 5, 9, 13, 17, 21, 25, 29, 33, 37, 41, 45, 49, 53, 57, 61};
  static const std::vector<int64_t> k64_32 = {1,  3,  5,  7,  9,  11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31,
                                              33, 35, 37, 39, 41, 43, 45, 47, 49, 51, 53, 55, 57, 59, 61, 63};
  static const std::vector<int64_t> k64_48 = {1,  2,  3,  4,  6,  7,  8,  10, 11, 12, 14, 15, 16, 18, 19, 20,
                                              22, 23, 24, 26, 27, 28, 30, 31, 32, 34, 35, 36, 38, 39, 40, 42,
                                              43, 44, 46, 47, 48, 50, 51, 52, 54, 55, 56, 58, 59, 60, 62, 63};
  // 32-beam lists: np.arange(1,32,4), np.arange(1,32,2), and the 24-beam list.
  static const std::vector<int64_t> k32_8 = {1, 5, 9, 13, 17, 21, 25, 29};
  static const std::vector<int64_t> k32_16 = {1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31};
  static const std::vector<int64_t> k32_24 = {1,  2,  3,  4,  6,  7,  8,  10, 11, 12, 14, 15,
                                              16, 18, 19, 20, 22, 23, 24, 26, 27, 28, 30, 31};
  const int s = static_cast<int>(severity);
  if (benchmark == Benchmark::kNuScenesC) {
    static const std::vector<int64_t>* lists[kNumSeverities] = {&k32_8, &k32_16, &k32_24};
    return *lists[s];
  }
  static const std::vector<int64_t>* lists[kNumSeverities] = {&k64_16, &k64_32, &k64_48};
  return *lists[s];
}

TrackedScan cross_sensor(const data::Scan& scan, Severity severity, uint64_t seed, const CorruptionContext& context) {
  (void)seed;
  return cross_sensor_with(scan, cross_sensor_beams(context.benchmark, severity), context);
}

TrackedScan cross_sensor_with(const data::Scan& scan, const std::vector<int64_t>& beams_removed,
                              const CorruptionContext& context) {
  const std::vector<float> p = detail::points_buffer(scan, "cross_sensor");
  const std::vector<int64_t> rings = detail::rings_of(scan, context);
  const std::vector<uint8_t> removed = detail::beam_mask(beams_removed);
  std::vector<float> out;
  std::vector<int64_t> source;
  size_t kept = 0;  // position among the points that survive the beam deletion
  for (size_t i = 0; i < rings.size(); ++i) {
    if (detail::in_beam_mask(removed, rings[i])) continue;
    if (kept++ % 2 == 0) detail::keep_point(p, i, out, source);
  }
  const size_t m = source.size();
  return detail::assemble(scan, std::move(out), std::move(source), std::vector<uint8_t>(m, 0), context,
                          "cross_sensor", &rings);
}

}  // namespace limoe::corrupt

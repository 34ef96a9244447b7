// scan_lidar(): one ray per (beam, column) into a dense buffer in parallel, then a serial pass that
// keeps the returns in the sensor's storage order.
#include "limoe/data/synthetic/lidar.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>

#include "limoe/data/synthetic/classes.h"
#include "limoe/data/synthetic/rng.h"

namespace limoe::data::synthetic {
namespace {

constexpr double kTwoPi = 6.283185307179586;

struct Slot {
  float x, y, z, intensity;
  uint16_t instance;
  uint8_t raw;
  bool valid;
};

}  // namespace

double beam_elevation(const LidarModel& m, int b) {
  if (m.beams <= 1) return m.fov_up;
  return m.fov_up - (m.fov_up - m.fov_down) * static_cast<double>(b) / (m.beams - 1);
}

LidarReturns scan_lidar(const SceneSnapshot& snapshot, const LidarModel& m, const Rigid& sensor_to_scene,
                        uint64_t seed) {
  const int B = m.beams, S = m.azimuth_steps;
  std::vector<Slot> slots(static_cast<size_t>(B) * S);
  // Where the spin starts varies from sweep to sweep, as on a real sensor.
  const double phase = unit_from_bits(hash_keys(seed, 0xA21u)) * kTwoPi / S;
  std::vector<double> cos_az(S), sin_az(S);
  for (int c = 0; c < S; ++c) {
    // Counter-clockwise from forward for ring-major files (the SemanticKITTI order, in which a ring
    // wraps from azimuth ~2pi back to ~0); clockwise for column-major ones (as the HDL-32E spins).
    const double az = (m.column_major ? -1.0 : 1.0) * (phase + kTwoPi * c / S);
    cos_az[c] = std::cos(az);
    sin_az[c] = std::sin(az);
  }
  const Vec3 origin = sensor_to_scene.t;
  const std::vector<SceneObject>& objects = snapshot.scene().objects;

  at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) {
    TraceScratch scratch = snapshot.make_scratch();
    SurfaceHit hit;
    for (int64_t b = b0; b < b1; ++b) {
      const double el = beam_elevation(m, static_cast<int>(b));
      const double ce = std::cos(el), se = std::sin(el);
      for (int c = 0; c < S; ++c) {
        Slot& slot = slots[static_cast<size_t>(b) * S + c];
        slot.valid = false;
        const Vec3 dl{ce * cos_az[c], ce * sin_az[c], se};
        const Vec3 d = sensor_to_scene.rotate(dl);
        if (!snapshot.trace(origin, d, m.max_range + 1.0, scratch, hit)) continue;
        Rng rng(hash_keys(seed, static_cast<uint64_t>(b), static_cast<uint64_t>(c)));
        const double cos_inc = std::abs(dot(hit.normal, d));
        const double refl = hit.object >= 0 ? objects[static_cast<size_t>(hit.object)].reflectivity
                                            : raw_class_info(hit.raw_class).reflectivity;
        // Lost returns: the configured dropout, plus grazing hits and weak far echoes.
        const double far = hit.t / m.max_range;
        const double p_drop = m.dropout + (cos_inc < 0.03 ? 0.5 : 0.0) + 0.25 * far * far * (1.0 - std::min(1.0, refl * 2));
        if (rng.uniform() < p_drop) continue;
        const double r = hit.t + m.range_noise * rng.normal();
        if (r > m.max_range || r < m.min_range) continue;
        const double intensity = std::clamp(refl * (0.35 + 0.65 * cos_inc) * (1.0 + 0.08 * rng.normal()), 0.0, 1.0);
        slot.x = static_cast<float>(dl.x * r);
        slot.y = static_cast<float>(dl.y * r);
        slot.z = static_cast<float>(dl.z * r);
        slot.intensity = static_cast<float>(intensity);
        slot.raw = hit.raw_class;
        slot.instance = hit.object >= 0 ? objects[static_cast<size_t>(hit.object)].instance : 0;
        slot.valid = true;
      }
    }
  });

  LidarReturns out;
  size_t n = 0;
  for (const Slot& s : slots) n += s.valid ? 1 : 0;
  out.points.reserve(n * 4);
  out.ring.reserve(n);
  out.raw_class.reserve(n);
  out.instance.reserve(n);
  auto push = [&](const Slot& s, int ring) {
    out.points.insert(out.points.end(), {s.x, s.y, s.z, s.intensity});
    out.ring.push_back(ring);
    out.raw_class.push_back(s.raw);
    out.instance.push_back(s.instance);
  };
  if (m.column_major) {
    for (int c = 0; c < S; ++c)
      for (int ring = 0; ring < B; ++ring) {  // ring 0 = bottom beam = b = B - 1
        const Slot& s = slots[static_cast<size_t>(B - 1 - ring) * S + c];
        if (s.valid) push(s, ring);
      }
  } else {
    for (int b = 0; b < B; ++b)
      for (int c = 0; c < S; ++c) {
        const Slot& s = slots[static_cast<size_t>(b) * S + c];
        if (s.valid) push(s, b);
      }
  }
  return out;
}

}  // namespace limoe::data::synthetic

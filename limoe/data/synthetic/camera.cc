// render_camera(): per pixel one primary ray and one shadow ray towards the sun; procedural
// textures from hashed value noise in object-local coordinates (so textures move with objects).
#include "limoe/data/synthetic/camera.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "limoe/data/synthetic/classes.h"
#include "limoe/data/synthetic/rng.h"

namespace limoe::data::synthetic {
namespace {

using Rgb = std::array<double, 3>;

inline double fract_mod(double x, double p) { return x - p * std::floor(x / p); }
inline double smooth(double t) { return t * t * (3 - 2 * t); }
inline Rgb scale(const Rgb& c, double s) { return {c[0] * s, c[1] * s, c[2] * s}; }
inline Rgb mix(const Rgb& a, const Rgb& b, double t) {
  return {a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t};
}
inline Rgb to_rgb(const std::array<float, 3>& c) { return {c[0], c[1], c[2]}; }

inline double lattice(int64_t x, int64_t y, int64_t z, uint32_t seed) {
  const uint64_t h = static_cast<uint64_t>(x) * 0x9E3779B185EBCA87ull ^ static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full ^
                     static_cast<uint64_t>(z) * 0x165667B19E3779F9ull ^ seed;
  return unit_from_bits(mix64(h));
}

// Value noise in [0, 1], trilinear between hashed lattice values.
double noise3(double x, double y, double z, uint32_t seed) {
  const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy), iz = static_cast<int64_t>(fz);
  const double tx = smooth(x - fx), ty = smooth(y - fy), tz = smooth(z - fz);
  double v[2];
  for (int k = 0; k < 2; ++k) {
    const double a = lattice(ix, iy, iz + k, seed), b = lattice(ix + 1, iy, iz + k, seed);
    const double c = lattice(ix, iy + 1, iz + k, seed), d = lattice(ix + 1, iy + 1, iz + k, seed);
    v[k] = (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
  }
  return v[0] + (v[1] - v[0]) * tz;
}

double fbm(Vec3 p, double freq, uint32_t seed) {
  return 0.6 * noise3(p.x * freq, p.y * freq, p.z * freq, seed) +
         0.4 * noise3(p.x * freq * 2.7, p.y * freq * 2.7, p.z * freq * 2.7, seed + 17);
}

// Coordinates on a box face: u across the face, v up it (from the bottom), and the half width.
void face_coords(const Primitive& p, const SurfaceHit& h, double& u, double& v, double& half_u) {
  if (h.face <= 1) {
    u = h.local.y;
    half_u = p.size.y;
  } else {
    u = h.local.x;
    half_u = p.size.x;
  }
  v = h.local.z + p.size.z;
}

Rgb ground_albedo(const Scene& scene, const SurfaceHit& h) {
  const Vec3 p = h.point;
  switch (h.raw_class) {
    case kLaneMarking:
      return scale({0.86, 0.86, 0.82}, 0.85 + 0.15 * noise3(p.x * 4, p.y * 4, 0, 11));
    case kRoad: {
      const double n = 0.78 + 0.3 * fbm(p, 1.3, 5) + 0.08 * noise3(p.x * 9, p.y * 9, 0, 6);
      return scale({0.30, 0.30, 0.32}, n);
    }
    default: {
      const Rgb grass = to_rgb(scene.grass);
      const Rgb dirt{0.42, 0.36, 0.25};
      const Rgb c = mix(grass, dirt, std::clamp(noise3(p.x * 0.25, p.y * 0.25, 0, 7) * 1.6 - 0.5, 0.0, 1.0));
      return scale(c, 0.7 + 0.45 * fbm(p, 2.5, 8));
    }
  }
}

Rgb object_albedo(const SceneObject& o, const Primitive& p, const SurfaceHit& h) {
  const Rgb base = to_rgb(o.albedo);
  const uint32_t seed = o.pattern;
  const Vec3 l = h.local;
  switch (o.texture) {
    case Texture::kPlain:
      return base;
    case Texture::kTiles: {
      if (h.face != 5) return scale({0.74, 0.73, 0.70}, 0.9 + 0.1 * noise3(l.x * 3, l.y * 3, l.z * 3, seed));
      const double gx = fract_mod(h.point.x, 0.6), gy = fract_mod(h.point.y, 0.6);
      const bool grout = gx < 0.03 || gy < 0.03;
      return scale(base, (grout ? 0.72 : 1.0) * (0.9 + 0.15 * noise3(h.point.x * 2, h.point.y * 2, 0, seed)));
    }
    case Texture::kFacade: {
      if (h.face >= 4) return scale({0.36, 0.35, 0.34}, 0.85 + 0.2 * fbm(l, 0.8, seed));
      double u, v, half_u;
      face_coords(p, h, u, v, half_u);
      const double floor_h = 2.8 + 0.8 * unit_from_bits(mix64(seed));
      const double spacing = 2.2 + 1.3 * unit_from_bits(mix64(seed + 1));
      const double win_w = spacing * (0.45 + 0.2 * unit_from_bits(mix64(seed + 2)));
      const double win_h = floor_h * (0.45 + 0.15 * unit_from_bits(mix64(seed + 3)));
      const double su = fract_mod(u + half_u, spacing), sv = fract_mod(v, floor_h);
      const bool edge = u + half_u < 0.6 || half_u - u < 0.6 || v > 2 * p.size.z - 0.5;
      const bool window = !edge && v > 0.8 && std::abs(su - spacing / 2) < win_w / 2 && std::abs(sv - floor_h * 0.55) < win_h / 2;
      if (window) {
        const double lit = lattice(static_cast<int64_t>(std::floor((u + half_u) / spacing)),
                                   static_cast<int64_t>(std::floor(v / floor_h)), h.face, seed);
        return lit > 0.9 ? Rgb{0.55, 0.5, 0.35} : scale({0.13, 0.17, 0.23}, 0.8 + 0.5 * lit);
      }
      return scale(base, 0.88 + 0.2 * fbm(l, 1.2, seed));
    }
    case Texture::kRoof:
      return scale(base, 0.9 + 0.1 * noise3(l.x, l.y, l.z, seed));
    case Texture::kFoliage:
      return scale(base, 0.5 + 0.65 * fbm(l, 2.2, seed));
    case Texture::kBark:
      return scale(base, 0.65 + 0.45 * noise3(l.x * 10, l.y * 10, l.z * 1.5, seed));
    case Texture::kMetal:
      return scale(base, 0.9 + 0.12 * noise3(l.x * 3, l.y * 3, l.z * 3, seed));
    case Texture::kPaint: {
      if (p.shape != Shape::kBox) return base;
      if (h.face <= 1 && std::abs(l.y) > p.size.y - 0.38 && l.z > p.size.z * 0.1)  // lamps in the corners
        return h.face == 1 ? Rgb{0.95, 0.93, 0.85} : Rgb{0.75, 0.06, 0.05};
      if (h.face <= 3 && l.z < -p.size.z + 0.12) return scale(base, 0.45);  // sill / bumper shade
      return base;
    }
    case Texture::kCabin: {
      if (p.shape != Shape::kBox || h.face >= 4) return base;
      double u, v, half_u;
      face_coords(p, h, u, v, half_u);
      const bool pillar = std::abs(u) > half_u - 0.12 || v < 0.08;
      return pillar ? base : Rgb{0.08, 0.10, 0.13};
    }
    case Texture::kTyre:
      return scale({0.05, 0.05, 0.05}, 0.8 + 0.4 * noise3(l.x * 6, l.y * 6, l.z * 6, seed));
    case Texture::kCloth:
      return scale(base, 0.85 + 0.2 * noise3(l.x * 12, l.y * 12, l.z * 12, seed));
    case Texture::kSkin:
      return base;
    case Texture::kConeStripes: {
      const double hz = l.z / p.size.z;
      return hz > 0.4 && hz < 0.58 ? Rgb{0.92, 0.92, 0.92} : base;
    }
    case Texture::kBarrierStripes:
      return fract_mod(l.x + l.z, 0.6) < 0.3 ? Rgb{0.9, 0.9, 0.88} : (base[0] > 0.6 && base[1] > 0.6 ? Rgb{0.75, 0.1, 0.08} : base);
    case Texture::kSlats: {
      const double su = fract_mod(l.x, 0.15);
      const double v = l.z + p.size.z;
      const bool rail = std::abs(v - 0.3) < 0.05 || std::abs(v - 2 * p.size.z + 0.15) < 0.05;
      return scale(base, rail ? 0.8 : (su < 0.035 ? 0.45 : 0.95 + 0.1 * noise3(l.x * 20, 0, l.z * 2, seed)));
    }
    case Texture::kSign: {
      const bool front = p.shape == Shape::kBox ? h.face == 1 : l.x > 0;
      if (!front) return {0.55, 0.56, 0.58};
      double rim;
      if (p.shape == Shape::kBox) rim = std::min(p.size.y - std::abs(l.y), p.size.z - std::abs(l.z));
      else rim = p.size.y - std::sqrt(l.y * l.y + l.z * l.z);
      if (rim < 0.05) return {0.92, 0.92, 0.92};
      if (std::abs(l.z) < 0.06 && std::abs(l.y) < p.size.y * 0.55) return {0.95, 0.95, 0.95};  // a bar symbol
      return base;
    }
  }
  return base;
}

Rgb sky_colour(const Scene& scene, Vec3 d) {
  const Rgb horizon{0.78, 0.84, 0.92}, zenith{0.36, 0.55, 0.86};
  Rgb c = mix(horizon, zenith, std::clamp(d.z * 2.5, 0.0, 1.0));
  const double s = std::max(0.0, dot(d, scene.sun));
  const double glow = std::pow(s, 64) * 0.6;
  return {c[0] + glow, c[1] + glow, c[2] + glow * 0.8};
}

}  // namespace

CameraImage render_camera(const SceneSnapshot& snap, const PinholeCamera& cam, uint64_t seed) {
  const int W = cam.width, H = cam.height;
  CameraImage out;
  out.rgb.assign(static_cast<size_t>(W) * H * 3, 0);
  out.mask.assign(static_cast<size_t>(W) * H, 0);
  const Scene& scene = snap.scene();
  const Vec3 origin = cam.cam_to_scene.t;
  const Rgb sun_colour{1.0, 0.97, 0.9};
  const Rgb horizon{0.78, 0.84, 0.92};

  at::parallel_for(0, H, 4, [&](int64_t r0, int64_t r1) {
    TraceScratch scratch = snap.make_scratch();
    SurfaceHit hit, shadow;
    for (int64_t v = r0; v < r1; ++v) {
      for (int u = 0; u < W; ++u) {
        const Vec3 dc{(u + 0.5 - cam.cx) / cam.fx, (static_cast<double>(v) + 0.5 - cam.cy) / cam.fy, 1.0};
        const Vec3 d = normalized(cam.cam_to_scene.rotate(dc));
        Rgb colour;
        uint8_t cls = kUnlabeled;
        if (snap.trace(origin, d, cam.max_distance, scratch, hit)) {
          cls = hit.raw_class;
          Rgb albedo;
          double contact = 1.0, specular = 0.0;
          if (hit.object < 0) {
            albedo = ground_albedo(scene, hit);
          } else {
            const SceneObject& o = scene.objects[static_cast<size_t>(hit.object)];
            albedo = object_albedo(o, snap.primitive(hit.object), hit);
            contact = 0.72 + 0.28 * std::min(1.0, hit.point.z / 0.6);  // soft darkening near the ground
            if (o.texture == Texture::kPaint || o.texture == Texture::kCabin) specular = 0.35;
          }
          double diffuse = std::max(0.0, dot(hit.normal, scene.sun));
          if (diffuse > 0 && snap.trace(hit.point + hit.normal * 1e-3, scene.sun, 80.0, scratch, shadow)) diffuse = 0;
          const double light = scene.ambient * contact;
          colour = {albedo[0] * (light + (1 - scene.ambient) * diffuse * sun_colour[0]),
                    albedo[1] * (light + (1 - scene.ambient) * diffuse * sun_colour[1]),
                    albedo[2] * (light + (1 - scene.ambient) * diffuse * sun_colour[2])};
          if (specular > 0 && diffuse > 0) {
            const Vec3 refl = d - hit.normal * (2 * dot(d, hit.normal));
            const double s = specular * std::pow(std::max(0.0, dot(refl, scene.sun)), 24);
            colour = {colour[0] + s, colour[1] + s, colour[2] + s};
          }
          colour = mix(colour, horizon, 1.0 - std::exp(-hit.t / 320.0));
        } else {
          colour = sky_colour(scene, d);
        }
        const size_t px = static_cast<size_t>(v) * W + u;
        const uint64_t nbits = hash_keys(seed, px);
        for (int ch = 0; ch < 3; ++ch) {
          const double grain = (static_cast<double>((nbits >> (ch * 8)) & 0xFF) / 255.0 - 0.5) * 0.016;
          const double val = std::clamp(colour[static_cast<size_t>(ch)] + grain, 0.0, 1.0);
          out.rgb[px * 3 + ch] = static_cast<uint8_t>(std::lround(val * 255.0));
        }
        out.mask[px] = cls;
      }
    }
  });
  return out;
}

}  // namespace limoe::data::synthetic

// Small double-precision vector/rotation types and analytic ray-primitive intersections used by
// the synthetic world's LiDAR and cameras.
// Not for: tensors or batched geometry (see limoe/geometry/); no general mesh support.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace limoe::data::synthetic {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(Vec3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator*(double s, Vec3 a) { return a * s; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalized(Vec3 a) {
  const double n = norm(a);
  return n > 0 ? a * (1.0 / n) : a;
}

// 3x3 rotation, row-major.
struct Mat3 {
  std::array<double, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};
  Vec3 operator*(Vec3 v) const {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
            m[6] * v.x + m[7] * v.y + m[8] * v.z};
  }
  Mat3 operator*(const Mat3& b) const;
  Mat3 transposed() const;
  static Mat3 rot_x(double a);
  static Mat3 rot_y(double a);
  static Mat3 rot_z(double a);
  // Hamilton quaternion [w, x, y, z] (as nuScenes / pyquaternion) <-> matrix.
  static Mat3 from_quaternion(const std::array<double, 4>& q);
  std::array<double, 4> to_quaternion() const;  // w >= 0
};

// Rigid transform p' = r * p + t ("a_to_b" maps coordinates of frame a into frame b).
struct Rigid {
  Mat3 r;
  Vec3 t;
  Vec3 apply(Vec3 p) const { return r * p + t; }
  Vec3 rotate(Vec3 d) const { return r * d; }
  Rigid operator*(const Rigid& b) const { return {r * b.r, r * b.t + t}; }  // this after b
  Rigid inverse() const;
  std::array<double, 16> matrix() const;  // 4x4 row-major
  static Rigid from_matrix(const std::array<double, 16>& m);
};

// Shapes the scenes are built from. All are posed by a centre and a yaw about +z (streets are
// level), which keeps the intersection code short and fast.
enum class Shape : uint8_t {
  kBox,        // centre, half extents, yaw
  kFrustum,    // vertical truncated cone (cylinder when r0 == r1): base centre, (r0, r1, height)
  kEllipsoid,  // centre, radii, yaw
};

struct Primitive {
  Shape shape = Shape::kBox;
  Vec3 center;   // box/ellipsoid: centre; frustum: centre of the bottom disc
  Vec3 size;     // box: half extents; ellipsoid: radii; frustum: (r0 bottom, r1 top, height)
  double yaw = 0;
  double cos_yaw = 1, sin_yaw = 0;  // cached by finalize()
  void finalize() {
    cos_yaw = std::cos(yaw);
    sin_yaw = std::sin(yaw);
  }
  // Axis-aligned bounds in x/y (for the ground grid) and the top height.
  void bounds_xy(double& x0, double& y0, double& x1, double& y1) const;
  double top() const;
};

// Closest hit with t in (t_min, t_max); returns false when none. `normal` is the outward unit
// normal in the scene frame, `local` the hit point in the primitive's own frame (for textures).
struct RayHit {
  double t = 0;
  Vec3 normal;
  Vec3 local;
  int face = 0;  // box: 0..5 = -x,+x,-y,+y,-z,+z; frustum: 0 side, 1 bottom, 2 top; ellipsoid: 0
};
bool intersect(const Primitive& p, Vec3 origin, Vec3 dir, double t_min, double t_max, RayHit& hit);

}  // namespace limoe::data::synthetic

// Rotations, rigid transforms and the three analytic ray-primitive tests of the synthetic world.
#include "limoe/data/synthetic/geometry.h"

#include <algorithm>

namespace limoe::data::synthetic {

Mat3 Mat3::operator*(const Mat3& b) const {
  Mat3 c;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      c.m[i * 3 + j] = m[i * 3 + 0] * b.m[0 * 3 + j] + m[i * 3 + 1] * b.m[1 * 3 + j] +
                       m[i * 3 + 2] * b.m[2 * 3 + j];
  return c;
}

Mat3 Mat3::transposed() const {
  Mat3 t;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t.m[i * 3 + j] = m[j * 3 + i];
  return t;
}

Mat3 Mat3::rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return Mat3{{1, 0, 0, 0, c, -s, 0, s, c}};
}
Mat3 Mat3::rot_y(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return Mat3{{c, 0, s, 0, 1, 0, -s, 0, c}};
}
Mat3 Mat3::rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return Mat3{{c, -s, 0, s, c, 0, 0, 0, 1}};
}

Mat3 Mat3::from_quaternion(const std::array<double, 4>& q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
  return Mat3{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
               2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),  //
               2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
}

std::array<double, 4> Mat3::to_quaternion() const {
  // Shepperd's method: pick the largest diagonal term so the square root is well conditioned.
  const double tr = m[0] + m[4] + m[8];
  std::array<double, 4> q{};
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    q = {0.25 * s, (m[7] - m[5]) / s, (m[2] - m[6]) / s, (m[3] - m[1]) / s};
  } else if (m[0] > m[4] && m[0] > m[8]) {
    const double s = std::sqrt(1.0 + m[0] - m[4] - m[8]) * 2;
    q = {(m[7] - m[5]) / s, 0.25 * s, (m[1] + m[3]) / s, (m[2] + m[6]) / s};
  } else if (m[4] > m[8]) {
    const double s = std::sqrt(1.0 + m[4] - m[0] - m[8]) * 2;
    q = {(m[2] - m[6]) / s, (m[1] + m[3]) / s, 0.25 * s, (m[5] + m[7]) / s};
  } else {
    const double s = std::sqrt(1.0 + m[8] - m[0] - m[4]) * 2;
    q = {(m[3] - m[1]) / s, (m[2] + m[6]) / s, (m[5] + m[7]) / s, 0.25 * s};
  }
  if (q[0] < 0)
    for (double& v : q) v = -v;
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= n;
  return q;
}

Rigid Rigid::inverse() const {
  const Mat3 rt = r.transposed();
  return {rt, rt * (t * -1.0)};
}

std::array<double, 16> Rigid::matrix() const {
  return {r.m[0], r.m[1], r.m[2], t.x, r.m[3], r.m[4], r.m[5], t.y,
          r.m[6], r.m[7], r.m[8], t.z, 0,      0,      0,      1};
}

Rigid Rigid::from_matrix(const std::array<double, 16>& a) {
  return {Mat3{{a[0], a[1], a[2], a[4], a[5], a[6], a[8], a[9], a[10]}}, {a[3], a[7], a[11]}};
}

void Primitive::bounds_xy(double& x0, double& y0, double& x1, double& y1) const {
  double ex = 0, ey = 0;
  switch (shape) {
    case Shape::kBox:
    case Shape::kEllipsoid: {
      const double c = std::abs(cos_yaw), s = std::abs(sin_yaw);
      ex = c * size.x + s * size.y;
      ey = s * size.x + c * size.y;
      break;
    }
    case Shape::kFrustum:
      ex = ey = std::max(size.x, size.y);
      break;
  }
  x0 = center.x - ex;
  x1 = center.x + ex;
  y0 = center.y - ey;
  y1 = center.y + ey;
}

double Primitive::top() const {
  switch (shape) {
    case Shape::kBox:
    case Shape::kEllipsoid:
      return center.z + size.z;
    case Shape::kFrustum:
      return center.z + size.z;
  }
  return center.z;
}

namespace {

// Into the primitive's yaw frame (about its centre).
inline Vec3 to_local(const Primitive& p, Vec3 v) {
  return {p.cos_yaw * v.x + p.sin_yaw * v.y, -p.sin_yaw * v.x + p.cos_yaw * v.y, v.z};
}
inline Vec3 from_local(const Primitive& p, Vec3 v) {
  return {p.cos_yaw * v.x - p.sin_yaw * v.y, p.sin_yaw * v.x + p.cos_yaw * v.y, v.z};
}

bool intersect_box(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, RayHit& hit) {
  const Vec3 lo = to_local(p, o - p.center);
  const Vec3 ld = to_local(p, d);
  const double oo[3] = {lo.x, lo.y, lo.z}, dd[3] = {ld.x, ld.y, ld.z};
  const double hh[3] = {p.size.x, p.size.y, p.size.z};
  double t_near = -1e300, t_far = 1e300;
  int axis = -1;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(dd[i]) < 1e-15) {
      if (std::abs(oo[i]) > hh[i]) return false;
      continue;
    }
    const double inv = 1.0 / dd[i];
    double t1 = (-hh[i] - oo[i]) * inv, t2 = (hh[i] - oo[i]) * inv;
    if (t1 > t2) std::swap(t1, t2);
    if (t1 > t_near) {
      t_near = t1;
      axis = i;
    }
    t_far = std::min(t_far, t2);
    if (t_near > t_far) return false;
  }
  // Rays that start inside a solid see nothing of it (sensors are never inside objects).
  if (axis < 0 || t_near <= t_min || t_near >= t_max) return false;
  Vec3 n{0, 0, 0};
  const bool positive = dd[axis] < 0;  // entering through the face that looks back at the ray
  const double sgn = positive ? 1.0 : -1.0;
  if (axis == 0) n.x = sgn;
  if (axis == 1) n.y = sgn;
  if (axis == 2) n.z = sgn;
  hit.t = t_near;
  hit.normal = from_local(p, n);
  hit.local = lo + ld * t_near;
  hit.face = axis * 2 + (positive ? 1 : 0);
  return true;
}

bool intersect_frustum(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, RayHit& hit) {
  const double r0 = p.size.x, r1 = p.size.y, h = p.size.z;
  const double ox = o.x - p.center.x, oy = o.y - p.center.y, w = o.z - p.center.z;
  const double k = (r1 - r0) / h;
  const double a = r0 + k * w, b = k * d.z;
  double best = t_max;
  int face = -1;
  // Side: (ox + t dx)^2 + (oy + t dy)^2 = (a + b t)^2, restricted to 0 <= z <= h and r >= 0.
  const double qa = d.x * d.x + d.y * d.y - b * b;
  const double qb = 2 * (ox * d.x + oy * d.y - a * b);
  const double qc = ox * ox + oy * oy - a * a;
  auto try_side = [&](double t) {
    if (t <= t_min || t >= best) return;
    const double z = w + t * d.z;
    if (z < 0 || z > h || a + b * t < 0) return;
    best = t;
    face = 0;
  };
  if (std::abs(qa) > 1e-14) {
    const double disc = qb * qb - 4 * qa * qc;
    if (disc >= 0) {
      const double sq = std::sqrt(disc);
      const double q = -0.5 * (qb + (qb >= 0 ? sq : -sq));
      try_side(q / qa);
      if (q != 0) try_side(qc / q);
    }
  } else if (std::abs(qb) > 1e-14) {
    try_side(-qc / qb);
  }
  // Caps.
  if (std::abs(d.z) > 1e-15) {
    const double caps[2] = {0.0, h};
    const double radii[2] = {r0, r1};
    for (int c = 0; c < 2; ++c) {
      const double t = (caps[c] - w) / d.z;
      if (t <= t_min || t >= best) continue;
      const double x = ox + t * d.x, y = oy + t * d.y;
      if (x * x + y * y <= radii[c] * radii[c]) {
        best = t;
        face = 1 + c;
      }
    }
  }
  if (face < 0) return false;
  hit.t = best;
  hit.local = {ox + best * d.x, oy + best * d.y, w + best * d.z};
  hit.face = face;
  if (face == 0) {
    const double r = a + b * best;
    hit.normal = normalized({hit.local.x, hit.local.y, -k * r});
  } else {
    hit.normal = {0, 0, face == 1 ? -1.0 : 1.0};
  }
  return true;
}

bool intersect_ellipsoid(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, RayHit& hit) {
  const Vec3 lo = to_local(p, o - p.center);
  const Vec3 ld = to_local(p, d);
  const Vec3 so{lo.x / p.size.x, lo.y / p.size.y, lo.z / p.size.z};
  const Vec3 sd{ld.x / p.size.x, ld.y / p.size.y, ld.z / p.size.z};
  const double qa = dot(sd, sd), qb = 2 * dot(so, sd), qc = dot(so, so) - 1;
  if (qc <= 0) return false;  // origin inside
  const double disc = qb * qb - 4 * qa * qc;
  if (disc < 0 || qb >= 0) return false;  // no hit, or the ellipsoid is behind the origin
  const double t = (-qb - std::sqrt(disc)) / (2 * qa);
  if (t <= t_min || t >= t_max) return false;
  const Vec3 l = lo + ld * t;
  hit.t = t;
  hit.local = l;
  hit.face = 0;
  hit.normal = normalized(from_local(
      p, {l.x / (p.size.x * p.size.x), l.y / (p.size.y * p.size.y), l.z / (p.size.z * p.size.z)}));
  return true;
}

}  // namespace

bool intersect(const Primitive& p, Vec3 origin, Vec3 dir, double t_min, double t_max, RayHit& hit) {
  switch (p.shape) {
    case Shape::kBox:
      return intersect_box(p, origin, dir, t_min, t_max, hit);
    case Shape::kFrustum:
      return intersect_frustum(p, origin, dir, t_min, t_max, hit);
    case Shape::kEllipsoid:
      return intersect_ellipsoid(p, origin, dir, t_min, t_max, hit);
  }
  return false;
}

}  // namespace limoe::data::synthetic

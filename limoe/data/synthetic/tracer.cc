// SceneSnapshot: pose the scene at one instant, bucket it in a 2D grid, and walk rays through
// the grid cell by cell (Amanatides-Woo) so each ray tests only the few solids near its path.
#include "limoe/data/synthetic/tracer.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace limoe::data::synthetic {

SceneSnapshot::SceneSnapshot(const Scene& scene, double time, double cell_size)
    : scene_(scene), time_(time), cell_(cell_size) {
  prims_.reserve(scene.objects.size());
  double bx0 = 1e300, by0 = 1e300, bx1 = -1e300, by1 = -1e300;
  std::vector<std::array<double, 4>> boxes;
  boxes.reserve(scene.objects.size());
  for (const SceneObject& o : scene.objects) {
    Primitive p = o.prim;
    p.center = p.center + o.velocity * time;
    prims_.push_back(p);
    std::array<double, 4> b{};
    p.bounds_xy(b[0], b[1], b[2], b[3]);
    boxes.push_back(b);
    bx0 = std::min(bx0, b[0]);
    by0 = std::min(by0, b[1]);
    bx1 = std::max(bx1, b[2]);
    by1 = std::max(by1, b[3]);
    z_top_ = std::max(z_top_, p.top());
  }
  if (prims_.empty()) return;
  x0_ = bx0 - 0.5;
  y0_ = by0 - 0.5;
  nx_ = std::max(1, static_cast<int>(std::ceil((bx1 + 0.5 - x0_) / cell_)));
  ny_ = std::max(1, static_cast<int>(std::ceil((by1 + 0.5 - y0_) / cell_)));
  auto cell_range = [&](const std::array<double, 4>& b, int& ix0, int& iy0, int& ix1, int& iy1) {
    ix0 = std::clamp(static_cast<int>(std::floor((b[0] - x0_) / cell_)), 0, nx_ - 1);
    iy0 = std::clamp(static_cast<int>(std::floor((b[1] - y0_) / cell_)), 0, ny_ - 1);
    ix1 = std::clamp(static_cast<int>(std::floor((b[2] - x0_) / cell_)), 0, nx_ - 1);
    iy1 = std::clamp(static_cast<int>(std::floor((b[3] - y0_) / cell_)), 0, ny_ - 1);
  };
  // Two passes (count, fill) give a compact CSR layout; order inside a cell is object order,
  // so traversal (and thus every result) is independent of threads.
  cell_start_.assign(static_cast<size_t>(nx_) * ny_ + 1, 0);
  for (const auto& b : boxes) {
    int ix0, iy0, ix1, iy1;
    cell_range(b, ix0, iy0, ix1, iy1);
    for (int iy = iy0; iy <= iy1; ++iy)
      for (int ix = ix0; ix <= ix1; ++ix) ++cell_start_[static_cast<size_t>(iy) * nx_ + ix + 1];
  }
  for (size_t i = 1; i < cell_start_.size(); ++i) cell_start_[i] += cell_start_[i - 1];
  cell_items_.resize(cell_start_.back());
  std::vector<uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (size_t k = 0; k < boxes.size(); ++k) {
    int ix0, iy0, ix1, iy1;
    cell_range(boxes[k], ix0, iy0, ix1, iy1);
    for (int iy = iy0; iy <= iy1; ++iy)
      for (int ix = ix0; ix <= ix1; ++ix) cell_items_[fill[static_cast<size_t>(iy) * nx_ + ix]++] = static_cast<uint32_t>(k);
  }
}

TraceScratch SceneSnapshot::make_scratch() const {
  TraceScratch s;
  s.stamp.assign(prims_.size(), 0);
  return s;
}

bool SceneSnapshot::trace(Vec3 o, Vec3 d, double t_max, TraceScratch& scratch, SurfaceHit& hit) const {
  constexpr double kEps = 1e-6;
  double best = t_max;
  int best_obj = -2;  // -2 none, -1 ground
  RayHit best_rh;
  if (d.z < -1e-12 && o.z > 0) {
    const double tg = -o.z / d.z;
    if (tg < best) {
      best = tg;
      best_obj = -1;
    }
  }
  double t_end = best;
  if (d.z > 1e-12) t_end = std::min(t_end, (z_top_ - o.z) / d.z);
  else if (o.z > z_top_) t_end = -1;  // above everything and not climbing

  if (!prims_.empty() && t_end > kEps) {
    if (++scratch.ray == 0) {  // stamp counter wrapped: clear the mailboxes
      std::fill(scratch.stamp.begin(), scratch.stamp.end(), 0);
      scratch.ray = 1;
    }
    // Clip the ray's xy projection to the grid rectangle.
    double ta = kEps, tb = t_end;
    const double gx1 = x0_ + nx_ * cell_, gy1 = y0_ + ny_ * cell_;
    const double oo[2] = {o.x, o.y}, dd[2] = {d.x, d.y}, lo[2] = {x0_, y0_}, hi[2] = {gx1, gy1};
    bool inside = true;
    for (int a = 0; a < 2 && inside; ++a) {
      if (std::abs(dd[a]) < 1e-15) {
        inside = oo[a] >= lo[a] && oo[a] <= hi[a];
      } else {
        double t1 = (lo[a] - oo[a]) / dd[a], t2 = (hi[a] - oo[a]) / dd[a];
        if (t1 > t2) std::swap(t1, t2);
        ta = std::max(ta, t1);
        tb = std::min(tb, t2);
        inside = ta <= tb;
      }
    }
    if (inside) {
      const double px = o.x + d.x * ta, py = o.y + d.y * ta;
      int ix = std::clamp(static_cast<int>(std::floor((px - x0_) / cell_)), 0, nx_ - 1);
      int iy = std::clamp(static_cast<int>(std::floor((py - y0_) / cell_)), 0, ny_ - 1);
      constexpr double kInf = std::numeric_limits<double>::infinity();
      const int step_x = d.x > 0 ? 1 : -1, step_y = d.y > 0 ? 1 : -1;
      double t_next_x = kInf, t_next_y = kInf, dt_x = kInf, dt_y = kInf;
      if (std::abs(d.x) > 1e-15) {
        const double edge = x0_ + (ix + (d.x > 0 ? 1 : 0)) * cell_;
        t_next_x = (edge - o.x) / d.x;
        dt_x = cell_ / std::abs(d.x);
      }
      if (std::abs(d.y) > 1e-15) {
        const double edge = y0_ + (iy + (d.y > 0 ? 1 : 0)) * cell_;
        t_next_y = (edge - o.y) / d.y;
        dt_y = cell_ / std::abs(d.y);
      }
      const uint32_t ray = scratch.ray;
      RayHit rh;
      while (true) {
        const size_t c = static_cast<size_t>(iy) * nx_ + ix;
        for (uint32_t k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
          const uint32_t obj = cell_items_[k];
          if (scratch.stamp[obj] == ray) continue;
          scratch.stamp[obj] = ray;
          if (intersect(prims_[obj], o, d, kEps, best, rh)) {
            best = rh.t;
            best_obj = static_cast<int>(obj);
            best_rh = rh;
          }
        }
        const double t_exit = std::min(t_next_x, t_next_y);
        // Anything in later cells lies beyond t_exit, so a hit before it is final.
        if (best <= t_exit || t_exit >= tb) break;
        if (t_next_x < t_next_y) {
          ix += step_x;
          t_next_x += dt_x;
          if (ix < 0 || ix >= nx_) break;
        } else {
          iy += step_y;
          t_next_y += dt_y;
          if (iy < 0 || iy >= ny_) break;
        }
      }
    }
  }
  if (best_obj == -2) return false;
  hit.t = best;
  hit.point = o + d * best;
  hit.object = best_obj;
  if (best_obj == -1) {
    hit.normal = {0, 0, 1};
    hit.local = hit.point;
    hit.face = 5;
    hit.raw_class = scene_.ground.classify(hit.point.x, hit.point.y);
  } else {
    hit.normal = best_rh.normal;
    hit.local = best_rh.local;
    hit.face = best_rh.face;
    hit.raw_class = scene_.objects[static_cast<size_t>(best_obj)].raw_class;
  }
  return true;
}

}  // namespace limoe::data::synthetic

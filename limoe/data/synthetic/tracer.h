// Closest-hit ray casting against a scene frozen at one instant: the primitives posed at time t,
// bucketed in a uniform 2D grid over the ground plane, plus the analytic ground plane z = 0.
// Not for: sensor models (lidar.h, camera.h) or scene layout.
#pragma once

#include <cstdint>
#include <vector>

#include "limoe/data/synthetic/scene.h"

namespace limoe::data::synthetic {

struct SurfaceHit {
  double t = 0;        // distance along the (unit) ray
  Vec3 point;          // scene frame
  Vec3 normal;         // outward unit normal, scene frame
  Vec3 local;          // primitive frame (ground: the scene point)
  int face = 0;
  int object = -1;     // index into Scene::objects; -1 = ground
  uint8_t raw_class = 0;
};

// Per-thread scratch (mailbox stamps so a primitive spanning many cells is tested once per ray).
struct TraceScratch {
  std::vector<uint32_t> stamp;
  uint32_t ray = 0;
};

class SceneSnapshot {
 public:
  SceneSnapshot(const Scene& scene, double time, double cell_size = 2.0);

  // Closest surface along origin + t * dir (dir unit length) with t in (1e-6, t_max).
  bool trace(Vec3 origin, Vec3 dir, double t_max, TraceScratch& scratch, SurfaceHit& hit) const;

  TraceScratch make_scratch() const;
  const Scene& scene() const { return scene_; }
  const Primitive& primitive(int i) const { return prims_[static_cast<size_t>(i)]; }
  double time() const { return time_; }

 private:
  const Scene& scene_;
  double time_;
  std::vector<Primitive> prims_;   // posed at time_
  double x0_ = 0, y0_ = 0, cell_ = 2.0, z_top_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<uint32_t> cell_start_;  // CSR over cells (nx * ny + 1)
  std::vector<uint32_t> cell_items_;
};

}  // namespace limoe::data::synthetic

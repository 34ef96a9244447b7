// build_scene(): lays out one street the way streets are built, from the kerb outwards:
// asphalt with lanes and markings, sidewalks, a frontage of buildings / yards / green strips,
// street furniture on the sidewalk, and road users in their places (parked in parking strips,
// driving in lanes, walking on sidewalks, cycling at the lane edge).
#include "limoe/data/synthetic/scene.h"

#include <algorithm>
#include <cmath>

#include "limoe/data/synthetic/classes.h"
#include "limoe/data/synthetic/rng.h"

namespace limoe::data::synthetic {
namespace {

using Rgb = std::array<float, 3>;
constexpr double kPi = 3.14159265358979323846;

double positive_mod(double x, double p) { return x - p * std::floor(x / p); }

Rgb jitter(Rng& rng, Rgb c, double amount) {
  const double s = 1.0 + rng.uniform(-amount, amount);
  Rgb out;
  for (int i = 0; i < 3; ++i)
    out[i] = static_cast<float>(std::clamp(c[i] * s * (1.0 + rng.uniform(-amount, amount) * 0.5), 0.0, 1.0));
  return out;
}

template <size_t N>
Rgb pick(Rng& rng, const Rgb (&palette)[N]) {
  return palette[static_cast<size_t>(rng.integer(0, static_cast<int64_t>(N) - 1))];
}

constexpr Rgb kBuildingColours[] = {{0.76f, 0.70f, 0.58f}, {0.60f, 0.32f, 0.25f}, {0.62f, 0.62f, 0.64f},
                                    {0.86f, 0.85f, 0.80f}, {0.80f, 0.72f, 0.45f}, {0.45f, 0.50f, 0.58f},
                                    {0.38f, 0.35f, 0.33f}, {0.70f, 0.55f, 0.45f}};
constexpr Rgb kCarColours[] = {{0.88f, 0.88f, 0.88f}, {0.08f, 0.08f, 0.09f}, {0.62f, 0.63f, 0.65f},
                               {0.40f, 0.41f, 0.43f}, {0.65f, 0.08f, 0.07f}, {0.10f, 0.22f, 0.55f},
                               {0.07f, 0.10f, 0.25f}, {0.15f, 0.35f, 0.20f}, {0.85f, 0.70f, 0.10f},
                               {0.40f, 0.27f, 0.17f}};
constexpr Rgb kTruckColours[] = {{0.92f, 0.92f, 0.90f}, {0.55f, 0.56f, 0.58f}, {0.15f, 0.30f, 0.60f},
                                 {0.70f, 0.12f, 0.10f}, {0.90f, 0.55f, 0.10f}, {0.20f, 0.45f, 0.25f}};
constexpr Rgb kClothColours[] = {{0.10f, 0.10f, 0.12f}, {0.15f, 0.20f, 0.40f}, {0.55f, 0.10f, 0.12f},
                                 {0.80f, 0.78f, 0.70f}, {0.30f, 0.45f, 0.25f}, {0.60f, 0.55f, 0.40f},
                                 {0.45f, 0.45f, 0.48f}, {0.85f, 0.60f, 0.15f}, {0.35f, 0.20f, 0.45f}};
constexpr Rgb kSkinColours[] = {{0.87f, 0.69f, 0.56f}, {0.72f, 0.53f, 0.40f}, {0.45f, 0.30f, 0.20f},
                                {0.95f, 0.80f, 0.70f}};
constexpr Rgb kSignColours[] = {{0.80f, 0.10f, 0.10f}, {0.10f, 0.25f, 0.70f}, {0.90f, 0.75f, 0.10f},
                                {0.92f, 0.92f, 0.92f}, {0.10f, 0.50f, 0.25f}};
constexpr Rgb kFenceColours[] = {{0.50f, 0.36f, 0.22f}, {0.45f, 0.47f, 0.50f}, {0.20f, 0.35f, 0.22f},
                                 {0.75f, 0.74f, 0.70f}};
constexpr Rgb kPoleColours[] = {{0.50f, 0.52f, 0.55f}, {0.16f, 0.26f, 0.19f}, {0.25f, 0.25f, 0.27f}};

enum class Style { kUrban, kSuburban, kBoulevard };

struct StyleParams {
  double p_building, p_parking, p_sidewalk_trees, ped_density, traffic_gap_min, traffic_gap_max;
  double sidewalk_min, sidewalk_max;
};

StyleParams params_for(Style s) {
  switch (s) {
    case Style::kUrban:
      return {0.88, 0.7, 0.3, 0.07, 8, 35, 2.5, 5.0};
    case Style::kSuburban:
      return {0.55, 0.5, 0.25, 0.02, 15, 60, 1.8, 3.0};
    case Style::kBoulevard:
      return {0.75, 0.6, 1.0, 0.05, 10, 45, 3.0, 5.0};
  }
  return {};
}

class Builder {
 public:
  Builder(Scene& scene, Rng& rng) : scene_(scene), rng_(rng) {}

  uint16_t new_instance() { return next_instance_++; }

  SceneObject& add(Shape shape, Vec3 center, Vec3 size, double yaw, uint8_t raw, Texture tex, Rgb albedo,
                   uint16_t instance = 0, Vec3 velocity = {}) {
    SceneObject o;
    o.prim.shape = shape;
    o.prim.center = center;
    o.prim.size = size;
    o.prim.yaw = yaw;
    o.prim.finalize();
    o.velocity = velocity;
    o.raw_class = raw;
    o.instance = instance;
    o.texture = tex;
    o.albedo = albedo;
    o.reflectivity = static_cast<float>(raw_class_info(raw).reflectivity * rng_.uniform(0.85, 1.15));
    o.pattern = static_cast<uint32_t>(rng_.next_u64());
    scene_.objects.push_back(o);
    return scene_.objects.back();
  }

  // A box given its footprint centre, bottom height and full sizes (length along local x).
  SceneObject& box(double x, double y, double z0, double lx, double ly, double lz, double yaw, uint8_t raw,
                   Texture tex, Rgb albedo, uint16_t instance = 0, Vec3 velocity = {}) {
    return add(Shape::kBox, {x, y, z0 + lz / 2}, {lx / 2, ly / 2, lz / 2}, yaw, raw, tex, albedo, instance,
               velocity);
  }

 private:
  Scene& scene_;
  Rng& rng_;
  uint16_t next_instance_ = 1;
};

// A local frame on the ground (position + heading) for composing multi-part objects.
struct Placement {
  double x, y, z, yaw;
  Vec3 at(double dx, double dy, double dz) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {x + c * dx - s * dy, y + s * dx + c * dy, z + dz};
  }
};

class StreetBuilder {
 public:
  StreetBuilder(const SceneSpec& spec, Scene& scene)
      : spec_(spec), scene_(scene), rng_(spec.seed), b_(scene, rng_) {}

  void build() {
    const double u = rng_.uniform();
    style_ = u < 0.4 ? Style::kUrban : (u < 0.7 ? Style::kSuburban : Style::kBoulevard);
    sp_ = params_for(style_);
    lay_out_road();
    lay_out_ego();
    lay_out_cross_streets();
    lay_out_sidewalks();
    plan_construction();
    for (int side : {-1, 1}) {
      lay_out_frontage(side);
      lay_out_sidewalk_trees(side);
      lay_out_lamps(side);
      lay_out_signs(side);
      lay_out_parked(side);
      lay_out_pedestrians(side);
    }
    lay_out_traffic();
    lay_out_cross_traffic();
    lay_out_cyclists();
    lay_out_construction();
    lay_out_stray_cones();
    lay_out_median();
    lay_out_light();
  }

 private:
  // ---- helpers ----
  double kerb(int side) const { return side > 0 ? g().road_left : -g().road_right; }  // |y| of kerb
  double sidewalk(int side) const { return side > 0 ? g().sidewalk_left : g().sidewalk_right; }
  GroundLayout& g() { return scene_.ground; }
  const GroundLayout& g() const { return scene_.ground; }

  bool near_cross(double x0, double x1, double margin) const {
    for (const CrossStreet& c : g().cross)
      if (x1 > c.x - c.half_width - margin && x0 < c.x + c.half_width + margin) return true;
    return false;
  }
  bool in_construction(double x0, double x1, int side) const {
    return has_construction_ && side == construction_side_ && x1 > construction_x0_ - 2 &&
           x0 < construction_x1_ + 2;
  }

  // ---- layout steps ----
  void lay_out_road() {
    lane_width_ = rng_.uniform(3.0, 3.6);
    n_right_ = rng_.chance(0.45) ? 2 : 1;
    n_left_ = rng_.chance(0.45) ? 2 : 1;
    park_right_ = rng_.chance(sp_.p_parking) ? rng_.uniform(2.1, 2.5) : 0.0;
    park_left_ = rng_.chance(sp_.p_parking) ? rng_.uniform(2.1, 2.5) : 0.0;
    GroundLayout& gl = g();
    gl.road_right = -(n_right_ * lane_width_ + park_right_);
    gl.road_left = n_left_ * lane_width_ + park_left_;
    gl.center_line = 0;
    gl.center_solid = rng_.chance(0.5);
    for (int i = 1; i < n_right_; ++i) gl.dashed_lines.push_back(-i * lane_width_);
    for (int i = 1; i < n_left_; ++i) gl.dashed_lines.push_back(i * lane_width_);
    if (park_right_ > 0) gl.edge_lines.push_back(-n_right_ * lane_width_);
    if (park_left_ > 0) gl.edge_lines.push_back(n_left_ * lane_width_);
    gl.dash_length = rng_.uniform(2.5, 4.0);
    gl.dash_period = gl.dash_length + rng_.uniform(4.0, 8.0);
    gl.sidewalk_right = rng_.uniform(sp_.sidewalk_min, sp_.sidewalk_max);
    gl.sidewalk_left = rng_.uniform(sp_.sidewalk_min, sp_.sidewalk_max);
    sidewalk_height_ = rng_.uniform(0.12, 0.18);
  }

  void lay_out_ego() {
    EgoTrack& e = scene_.ego;
    ego_lane_ = static_cast<int>(rng_.integer(0, n_right_ - 1));
    e.x0 = 0;
    e.y0 = -(ego_lane_ + 0.5) * lane_width_ + rng_.uniform(-0.2, 0.2);
    e.speed = rng_.chance(0.12) ? 0.0 : rng_.uniform(3.0, 13.0);
    if (e.speed * spec_.duration > 250) e.speed = 250 / spec_.duration;
    e.sway_amplitude = e.speed > 0.5 ? rng_.uniform(0.0, 0.3) : 0.0;
    e.sway_frequency = rng_.uniform(0.2, 0.6);
    e.sway_phase = rng_.uniform(0, 2 * kPi);
    travel_ = e.speed * spec_.duration;
    x_lo_ = -spec_.view_range - 10;
    x_hi_ = travel_ + spec_.view_range + 10;
  }

  void lay_out_cross_streets() {
    const double u = rng_.uniform();
    const int n = u < 0.35 ? 0 : (u < 0.85 ? 1 : 2);
    for (int k = 0; k < n; ++k) {
      for (int attempt = 0; attempt < 10; ++attempt) {
        const double x = rng_.uniform(x_lo_ + 25, x_hi_ - 25);
        bool ok = true;
        for (const CrossStreet& c : g().cross) ok = ok && std::abs(c.x - x) > 45;
        if (!ok) continue;
        g().cross.push_back({x, rng_.uniform(4.0, 7.0)});
        break;
      }
    }
    std::sort(g().cross.begin(), g().cross.end(),
              [](const CrossStreet& a, const CrossStreet& b) { return a.x < b.x; });
  }

  // Intervals of the main street's x range that are not cut by a cross street (+ margin).
  std::vector<std::pair<double, double>> free_intervals(double margin) const {
    std::vector<std::pair<double, double>> out;
    double a = x_lo_;
    for (const CrossStreet& c : g().cross) {
      const double b = c.x - c.half_width - margin;
      if (b > a) out.emplace_back(a, b);
      a = c.x + c.half_width + margin;
    }
    if (x_hi_ > a) out.emplace_back(a, x_hi_);
    return out;
  }

  void lay_out_sidewalks() {
    const Rgb tile = jitter(rng_, {0.66f, 0.64f, 0.60f}, 0.08);
    for (int side : {-1, 1}) {
      const double w = sidewalk(side), y = side * (kerb(side) + w / 2);
      for (auto [a, b] : free_intervals(0.0))
        b_.box((a + b) / 2, y, 0, b - a, w, sidewalk_height_, 0, kSidewalk, Texture::kTiles, tile);
      // The cross streets' own sidewalks run along y, from the main sidewalk's back edge outwards.
      for (const CrossStreet& c : g().cross) {
        const double y0 = kerb(side) + w, len = spec_.view_range + 20;
        for (int e : {-1, 1}) {
          const double x = c.x + e * (c.half_width + 1.25);
          b_.box(x, side * (y0 + len / 2), 0, 2.5, len, sidewalk_height_, 0, kSidewalk, Texture::kTiles, tile);
        }
      }
    }
  }

  void plan_construction() {
    has_construction_ = rng_.chance(0.6);
    if (!has_construction_) return;
    construction_side_ = rng_.chance(0.5) ? 1 : -1;
    for (int attempt = 0; attempt < 10; ++attempt) {
      const double len = rng_.uniform(10, 25);
      const double x0 = rng_.uniform(-spec_.view_range * 0.5, travel_ + spec_.view_range * 0.6);
      if (near_cross(x0, x0 + len, 6)) continue;
      construction_x0_ = x0;
      construction_x1_ = x0 + len;
      return;
    }
    has_construction_ = false;
  }

  Rgb foliage() { return jitter(rng_, {0.20f, 0.40f, 0.12f}, 0.25); }

  void tree(double x, double y, double z0, double scale) {
    const double trunk_h = rng_.uniform(2.2, 3.8) * scale;
    const double r0 = rng_.uniform(0.15, 0.28) * scale;
    SceneObject& t = b_.add(Shape::kFrustum, {x, y, z0}, {r0, r0 * 0.7, trunk_h + 0.6}, 0, kTrunk, Texture::kBark,
                            jitter(rng_, {0.36f, 0.26f, 0.17f}, 0.15));
    (void)t;
    const double rx = rng_.uniform(1.4, 3.0) * scale, rz = rng_.uniform(1.4, 2.8) * scale;
    // Crowns start above head height so that no sensor or pedestrian stands inside one.
    const double cz = std::max(z0 + trunk_h + 0.4 * rz, z0 + 2.7 + rz);
    b_.add(Shape::kEllipsoid, {x, y, cz}, {rx, rx * rng_.uniform(0.85, 1.15), rz}, rng_.uniform(0, kPi),
           kVegetation, Texture::kFoliage, foliage());
    if (rng_.chance(0.4))  // a second lobe makes crowns less regular
      b_.add(Shape::kEllipsoid, {x + rng_.uniform(-0.8, 0.8), y + rng_.uniform(-0.8, 0.8), cz + rz * 0.5},
             {rx * 0.7, rx * 0.7, rz * 0.7}, 0, kVegetation, Texture::kFoliage, foliage());
  }

  void bush(double x, double y) {
    const double r = rng_.uniform(0.5, 1.3);
    b_.add(Shape::kEllipsoid, {x, y, r * 0.6}, {r, r * rng_.uniform(0.8, 1.3), r * 0.8}, rng_.uniform(0, kPi),
           kVegetation, Texture::kFoliage, foliage());
  }

  void fence_along_x(double x0, double x1, double y, double height, Rgb colour) {
    if (x1 - x0 < 0.5) return;
    b_.box((x0 + x1) / 2, y, 0, x1 - x0, 0.06, height, 0, kFence, Texture::kSlats, colour);
  }

  void hedge_along_x(double x0, double x1, double y, double depth) {
    if (x1 - x0 < 0.5) return;
    b_.box((x0 + x1) / 2, y, 0, x1 - x0, depth, rng_.uniform(0.8, 1.6), 0, kVegetation, Texture::kFoliage,
           foliage());
  }

  void building(double x0, double x1, int side, double setback) {
    const double w = x1 - x0;
    double h_lo = 9, h_hi = 32;
    if (style_ == Style::kSuburban) h_lo = 4, h_hi = 9;
    if (style_ == Style::kBoulevard) h_lo = 7, h_hi = 22;
    const double h = rng_.uniform(h_lo, h_hi);
    const double depth = rng_.uniform(8, 22);
    const double front = kerb(side) + sidewalk(side) + setback;
    const Rgb colour = jitter(rng_, pick(rng_, kBuildingColours), 0.1);
    b_.box(x0 + w / 2, side * (front + depth / 2), 0, w, depth, h, 0, kBuilding, Texture::kFacade, colour);
    if (style_ != Style::kSuburban && rng_.chance(0.3) && w > 8) {  // a set-back upper tier
      const double inset = rng_.uniform(2, 4), extra = rng_.uniform(4, 12);
      b_.box(x0 + w / 2, side * (front + inset + (depth - inset) / 2), h, w - 2, depth - inset, extra, 0, kBuilding,
             Texture::kFacade, jitter(rng_, colour, 0.05));
    }
  }

  void lay_out_frontage(int side) {
    const double front = kerb(side) + sidewalk(side);
    for (auto [a, b] : free_intervals(3.0)) {
      double x = a;
      while (x < b) {
        if (rng_.chance(sp_.p_building)) {
          double w = style_ == Style::kSuburban ? rng_.uniform(8, 16) : rng_.uniform(10, 30);
          w = std::min(w, b - x);
          if (w < 4) break;
          double setback = 0;
          if (style_ == Style::kUrban) setback = rng_.chance(0.75) ? 0.0 : rng_.uniform(0.5, 3.0);
          if (style_ == Style::kBoulevard) setback = rng_.uniform(0.0, 3.0);
          if (style_ == Style::kSuburban) setback = rng_.uniform(3.0, 9.0);
          building(x, x + w, side, setback);
          if (setback > 2.5) {  // front yard: fence or hedge at the sidewalk, maybe a tree or bush
            const double u = rng_.uniform();
            if (u < 0.45) fence_along_x(x + 0.2, x + w - 0.2, side * (front + 0.1), rng_.uniform(0.9, 1.6),
                                        pick(rng_, kFenceColours));
            else if (u < 0.75) hedge_along_x(x + 0.3, x + w - 0.3, side * (front + 0.5), 0.8);
            if (rng_.chance(0.5)) tree(x + rng_.uniform(2, w - 2), side * (front + setback * 0.5), 0, 0.9);
            if (rng_.chance(0.5)) bush(x + rng_.uniform(1, w - 1), side * (front + rng_.uniform(1.5, setback - 0.8)));
          }
          x += w;
          const double gap = style_ == Style::kUrban ? (rng_.chance(0.6) ? 0.0 : rng_.uniform(1, 6))
                                                     : rng_.uniform(3, 12);
          if (gap > 2 && rng_.chance(0.3)) bush(x + gap / 2, side * (front + rng_.uniform(1, 4)));
          x += gap;
        } else {  // green strip: terrain with trees and bushes, often fenced
          const double w = std::min(rng_.uniform(10, 30), b - x);
          if (w < 3) break;
          const int trees = static_cast<int>(rng_.integer(0, 4));
          for (int i = 0; i < trees; ++i)
            tree(x + rng_.uniform(1.5, w - 1.5), side * (front + rng_.uniform(2.5, 16)), 0, rng_.uniform(0.9, 1.4));
          const int bushes = static_cast<int>(rng_.integer(0, 5));
          for (int i = 0; i < bushes; ++i) bush(x + rng_.uniform(1, w - 1), side * (front + rng_.uniform(1.5, 14)));
          if (rng_.chance(0.4))
            fence_along_x(x + 0.2, x + w - 0.2, side * (front + 0.15), rng_.uniform(1.0, 1.8), pick(rng_, kFenceColours));
          else if (rng_.chance(0.25))
            hedge_along_x(x + 0.3, x + w - 0.3, side * (front + 0.6), rng_.uniform(0.6, 1.1));
          x += w;
        }
      }
    }
  }

  void lay_out_sidewalk_trees(int side) {
    const double w = sidewalk(side);
    if (w < 2.4 || !rng_.chance(sp_.p_sidewalk_trees)) return;
    const double spacing = rng_.uniform(7, 13);
    double x = x_lo_ + rng_.uniform(0, spacing);
    for (; x < x_hi_; x += spacing * rng_.uniform(0.85, 1.15)) {
      if (near_cross(x, x, 3) || rng_.chance(0.1)) continue;
      tree(x, side * (kerb(side) + 0.9), sidewalk_height_, 1.0);
      tree_x_[side > 0].push_back(x);
    }
  }

  bool near_tree(int side, double x, double margin) const {
    for (double t : tree_x_[side > 0])
      if (std::abs(t - x) < margin) return true;
    return false;
  }

  void sign_plate(double x, double y, double z, double facing_yaw) {
    const Rgb colour = pick(rng_, kSignColours);
    const double w = rng_.uniform(0.55, 0.9);
    if (rng_.chance(0.5)) {  // round sign: a flat ellipsoid is a disc
      b_.add(Shape::kEllipsoid, {x, y, z}, {0.03, w / 2, w / 2}, facing_yaw, kTrafficSign, Texture::kSign, colour);
    } else {
      const double h = w * rng_.uniform(0.8, 1.4);
      b_.add(Shape::kBox, {x, y, z}, {0.025, w / 2, h / 2}, facing_yaw, kTrafficSign, Texture::kSign, colour);
    }
  }

  void sign_post(double x, double y, int side) {
    const double h = rng_.uniform(2.4, 3.2), r = rng_.uniform(0.035, 0.06);
    b_.add(Shape::kFrustum, {x, y, sidewalk_height_}, {r, r, h}, 0, kPole, Texture::kMetal, pick(rng_, kPoleColours));
    // The face looks at the traffic of its side (right-hand traffic: +x on the right side).
    const double facing = side < 0 ? kPi : 0.0;
    sign_plate(x + (side < 0 ? -1 : 1) * (r + 0.03), y, sidewalk_height_ + h - 0.35, facing);
  }

  void lay_out_lamps(int side) {
    const double spacing = rng_.uniform(18, 35);
    const Rgb colour = pick(rng_, kPoleColours);
    const double h = rng_.uniform(6, 9), r = rng_.uniform(0.08, 0.13), arm = rng_.uniform(1.2, 2.5);
    for (double x = x_lo_ + rng_.uniform(0, spacing); x < x_hi_; x += spacing) {
      if (near_cross(x, x, 2) || near_tree(side, x, 2.0) || in_construction(x, x, side)) continue;
      const double y = side * (kerb(side) + 0.45);
      b_.add(Shape::kFrustum, {x, y, sidewalk_height_}, {r * 1.3, r, h}, 0, kPole, Texture::kMetal, colour);
      const double zt = sidewalk_height_ + h - 0.15;
      b_.add(Shape::kBox, {x, y - side * arm / 2, zt}, {0.05, arm / 2, 0.05}, 0, kPole, Texture::kMetal, colour);
      b_.add(Shape::kBox, {x, y - side * arm, zt - 0.08}, {0.28, 0.16, 0.07}, 0, kPole, Texture::kMetal, colour);
      if (rng_.chance(0.25)) sign_plate(x + (side < 0 ? -1 : 1) * (r + 0.05), y, sidewalk_height_ + 2.6, side < 0 ? kPi : 0.0);
    }
  }

  void lay_out_signs(int side) {
    for (const CrossStreet& c : g().cross)
      for (int e : {-1, 1})
        if (rng_.chance(0.75)) sign_post(c.x + e * (c.half_width + 3.0), side * (kerb(side) + 0.4), side);
    const int extra = static_cast<int>(rng_.integer(1, 4));
    for (int i = 0; i < extra; ++i) {
      const double x = rng_.uniform(x_lo_, x_hi_);
      if (near_cross(x, x, 3) || near_tree(side, x, 1.5)) continue;
      sign_post(x, side * (kerb(side) + 0.4), side);
    }
  }

  // ---- road users ----
  void car(const Placement& p, uint8_t raw, Vec3 velocity) {
    const uint16_t id = b_.new_instance();
    const double l = rng_.uniform(3.9, 4.9), w = rng_.uniform(1.7, 1.95), h = rng_.uniform(1.4, 1.75);
    const Rgb paint = jitter(rng_, pick(rng_, kCarColours), 0.05);
    const double clear = 0.28, body_h = (h - clear) * rng_.uniform(0.5, 0.58), cabin_h = h - clear - body_h;
    const double cabin_l = l * rng_.uniform(0.48, 0.6), cabin_dx = -l * rng_.uniform(0.02, 0.1);
    auto part = [&](Vec3 c, Vec3 half, Texture tex, Rgb col) {
      b_.add(Shape::kBox, c, half, p.yaw, raw, tex, col, id, velocity);
    };
    part(p.at(0, 0, clear + body_h / 2), {l / 2, w / 2, body_h / 2}, Texture::kPaint, paint);
    part(p.at(cabin_dx, 0, clear + body_h + cabin_h / 2), {cabin_l / 2, w / 2 - 0.08, cabin_h / 2}, Texture::kCabin,
         paint);
    const Rgb tyre{0.05f, 0.05f, 0.05f};
    for (int fx : {-1, 1})
      for (int fy : {-1, 1})
        part(p.at(fx * l * 0.32, fy * (w / 2 - 0.1), 0.32), {0.32, 0.12, 0.32}, Texture::kTyre, tyre);
  }

  void truck(const Placement& p, uint8_t raw, Vec3 velocity, double length) {
    const uint16_t id = b_.new_instance();
    const double w = rng_.uniform(2.3, 2.5), cab_l = rng_.uniform(1.9, 2.4), cab_h = rng_.uniform(2.6, 3.1);
    const double cargo_l = length - cab_l - 0.3, cargo_h = rng_.uniform(3.0, 3.8);
    const Rgb cab = jitter(rng_, pick(rng_, kTruckColours), 0.05), cargo = jitter(rng_, pick(rng_, kTruckColours), 0.05);
    auto part = [&](Vec3 c, Vec3 half, Texture tex, Rgb col) {
      b_.add(Shape::kBox, c, half, p.yaw, raw, tex, col, id, velocity);
    };
    const double front = length / 2;
    part(p.at(front - cab_l / 2, 0, 0.5 + (cab_h - 0.5) / 2), {cab_l / 2, w / 2, (cab_h - 0.5) / 2}, Texture::kCabin, cab);
    part(p.at(front - cab_l - 0.3 - cargo_l / 2, 0, 0.55 + (cargo_h - 0.55) / 2), {cargo_l / 2, w / 2, (cargo_h - 0.55) / 2},
         Texture::kPaint, cargo);
    const Rgb tyre{0.05f, 0.05f, 0.05f};
    for (double fx : {front - cab_l / 2, front - cab_l - 0.3 - cargo_l * 0.7, front - cab_l - 0.3 - cargo_l * 0.85})
      for (int fy : {-1, 1}) part(p.at(fx, fy * (w / 2 - 0.15), 0.5), {0.5, 0.15, 0.5}, Texture::kTyre, tyre);
  }

  void lay_out_parked(int side) {
    const double strip = side > 0 ? park_left_ : park_right_;
    if (strip <= 0) return;
    const double y = side * (kerb(side) - strip / 2);
    double x = x_lo_ + rng_.uniform(0, 5);
    while (x < x_hi_) {
      const bool is_truck = rng_.chance(0.08);
      const double l = is_truck ? rng_.uniform(6.5, 9.0) : 4.9;
      if (rng_.chance(0.2)) {
        x += rng_.uniform(6, 20);
        continue;
      }
      if (!near_cross(x, x + l, 6) && !in_construction(x, x + l, side)) {
        // Parked with the flow of their side (right-hand traffic).
        const Placement p{x + l / 2, y + rng_.uniform(-0.15, 0.15), 0, (side < 0 ? 0.0 : kPi) + rng_.uniform(-0.04, 0.04)};
        if (is_truck) truck(p, kTruck, {}, l);
        else car(p, kCar, {});
      }
      x += l + rng_.uniform(0.8, 3.5);
    }
  }

  void lay_out_traffic() {
    const EgoTrack& e = scene_.ego;
    for (int side : {-1, 1}) {
      const int lanes = side < 0 ? n_right_ : n_left_;
      for (int i = 0; i < lanes; ++i) {
        const bool ego_lane = side < 0 && i == ego_lane_;
        const double dir = side < 0 ? 1.0 : -1.0;
        double speed = ego_lane ? e.speed : (rng_.chance(0.12) ? 0.0 : rng_.uniform(4, 14));
        const double y = side * (i + 0.5) * lane_width_;
        const double drift = dir * speed * spec_.duration;
        const double a = x_lo_ - std::max(0.0, drift), b = x_hi_ - std::min(0.0, drift);
        double x = a + rng_.uniform(0, sp_.traffic_gap_max);
        while (x < b) {
          const bool is_truck = rng_.chance(0.12);
          const double l = is_truck ? rng_.uniform(7, 10) : 4.9;
          // Same lane, same speed: the ego keeps its distance to the cars ahead and behind.
          const bool clear_of_ego = !ego_lane || x + l < e.x0 - 9 || x > e.x0 + 12;
          if (clear_of_ego) {
            const Placement p{x + l / 2, y + rng_.uniform(-0.2, 0.2), 0, (dir > 0 ? 0.0 : kPi) + rng_.uniform(-0.02, 0.02)};
            const Vec3 v{dir * speed, 0, 0};
            if (is_truck) truck(p, kTruck, v, l);
            else car(p, speed > 0.3 ? kMovingCar : kCar, v);
          }
          x += l + rng_.uniform(sp_.traffic_gap_min, sp_.traffic_gap_max);
        }
      }
    }
  }

  void lay_out_cross_traffic() {
    // Cars waiting on the cross streets, a little back from the main road (they never cross it,
    // so they cannot run into the ego).
    for (const CrossStreet& c : g().cross) {
      for (int side : {-1, 1}) {
        if (!rng_.chance(0.6)) continue;
        const int n = static_cast<int>(rng_.integer(1, 3));
        double d = kerb(side) + sidewalk(side) + rng_.uniform(2, 5);
        for (int k = 0; k < n; ++k) {
          // Right-hand traffic on the cross street: vehicles approaching the main road.
          const double lane_x = c.x + (side > 0 ? 1 : -1) * c.half_width * 0.45;
          const Placement p{lane_x, side * (d + 2.45), 0, (side > 0 ? -kPi / 2 : kPi / 2) + rng_.uniform(-0.03, 0.03)};
          car(p, kCar, {});
          d += 4.9 + rng_.uniform(1, 3);
        }
      }
    }
  }

  void pedestrian(double x, double y, double z0, double yaw, Vec3 velocity) {
    const uint16_t id = b_.new_instance();
    const double h = rng_.uniform(1.5, 1.95);
    const Rgb legs = pick(rng_, kClothColours), shirt = pick(rng_, kClothColours), skin = pick(rng_, kSkinColours);
    const Placement p{x, y, z0, yaw};
    const double leg_h = 0.47 * h;
    b_.add(Shape::kFrustum, p.at(0, 0, 0), {0.15, 0.19, leg_h}, 0, kPedestrian, Texture::kCloth, legs, id, velocity);
    b_.add(Shape::kEllipsoid, p.at(0, 0, leg_h + 0.17 * h), {0.15, 0.24, 0.2 * h}, yaw, kPedestrian, Texture::kCloth,
           shirt, id, velocity);
    b_.add(Shape::kEllipsoid, p.at(0.02, 0, h - 0.115), {0.1, 0.09, 0.115}, yaw, kPedestrian, Texture::kSkin, skin, id,
           velocity);
  }

  void lay_out_pedestrians(int side) {
    const double w = sidewalk(side);
    const int n = static_cast<int>(sp_.ped_density * (x_hi_ - x_lo_) * rng_.uniform(0.5, 1.5));
    for (int i = 0; i < n; ++i) {
      const double x = rng_.uniform(x_lo_, x_hi_);
      if (near_cross(x, x, 0.5)) continue;
      const double y = side * (kerb(side) + rng_.uniform(std::min(0.8, w * 0.4), std::max(w - 0.4, w * 0.6)));
      if (rng_.chance(0.6)) {
        const double dir = rng_.chance(0.5) ? 1.0 : -1.0, v = rng_.uniform(0.8, 1.7);
        pedestrian(x, y, sidewalk_height_, dir > 0 ? 0.0 : kPi, {dir * v, 0, 0});
      } else {
        pedestrian(x, y, sidewalk_height_, rng_.uniform(0, 2 * kPi), {});
      }
    }
    // A few on the cross streets' sidewalks, walking towards or away from the main street.
    for (const CrossStreet& c : g().cross) {
      const int m = static_cast<int>(rng_.integer(0, 3));
      for (int i = 0; i < m; ++i) {
        const double x = c.x + (rng_.chance(0.5) ? 1 : -1) * (c.half_width + 1.25);
        const double y = side * (kerb(side) + sidewalk(side) + rng_.uniform(1, 30));
        const double dir = rng_.chance(0.5) ? 1.0 : -1.0;
        pedestrian(x, y, sidewalk_height_, dir * kPi / 2, {0, dir * rng_.uniform(0.8, 1.5), 0});
      }
    }
  }

  void cyclist(double x, double y, double yaw, Vec3 velocity) {
    const uint16_t id = b_.new_instance();
    const Placement p{x, y, 0, yaw};
    const Rgb frame = pick(rng_, kCarColours), shirt = pick(rng_, kClothColours), skin = pick(rng_, kSkinColours);
    const Rgb tyre{0.06f, 0.06f, 0.06f};
    auto part = [&](Shape s, Vec3 c, Vec3 half, Texture tex, Rgb col) {
      b_.add(s, c, half, yaw, kCyclist, tex, col, id, velocity);
    };
    for (double fx : {-0.52, 0.52}) part(Shape::kEllipsoid, p.at(fx, 0, 0.34), {0.34, 0.03, 0.34}, Texture::kTyre, tyre);
    part(Shape::kBox, p.at(0, 0, 0.6), {0.45, 0.03, 0.12}, Texture::kMetal, frame);
    part(Shape::kBox, p.at(0.5, 0, 1.0), {0.04, 0.28, 0.03}, Texture::kMetal, frame);
    part(Shape::kBox, p.at(-0.1, 0, 0.78), {0.14, 0.15, 0.25}, Texture::kCloth, pick(rng_, kClothColours));
    part(Shape::kEllipsoid, p.at(0.08, 0, 1.28), {0.28, 0.2, 0.3}, Texture::kCloth, shirt);
    part(Shape::kEllipsoid, p.at(0.28, 0, 1.66), {0.11, 0.1, 0.12}, Texture::kSkin, skin);
  }

  void lay_out_cyclists() {
    if (!rng_.chance(0.85)) return;
    const EgoTrack& e = scene_.ego;
    const int n = static_cast<int>(rng_.integer(1, 5));
    for (int k = 0; k < n; ++k) {
      const int side = rng_.chance(0.6) ? -1 : 1;
      const int lanes = side < 0 ? n_right_ : n_left_;
      const double y = side * (lanes * lane_width_ - 0.45);
      const double dir = side < 0 ? 1.0 : -1.0, v = rng_.uniform(3, 7);
      for (int attempt = 0; attempt < 8; ++attempt) {
        const double x = rng_.uniform(x_lo_ * 0.6, x_hi_ * 0.8);
        // Never let the ego drive through a cyclist sharing its lane (relative motion is linear,
        // so checking both ends of the drive suffices).
        if (side < 0 && ego_lane_ == n_right_ - 1) {
          const double d0 = x - e.x0, d1 = x + dir * v * spec_.duration - (e.x0 + e.speed * spec_.duration);
          if ((d0 > 0) != (d1 > 0) || std::min(std::abs(d0), std::abs(d1)) < 8) continue;
        }
        cyclist(x, y, dir > 0 ? 0.0 : kPi, {dir * v, 0, 0});
        break;
      }
    }
  }

  void cone(double x, double y, double z0) {
    const uint16_t id = b_.new_instance();
    const Rgb orange = jitter(rng_, {0.95f, 0.40f, 0.05f}, 0.05);
    const double r = rng_.uniform(0.15, 0.2), h = rng_.uniform(0.6, 0.8);
    b_.box(x, y, z0, 0.4, 0.4, 0.03, rng_.uniform(0, kPi), kTrafficCone, Texture::kPlain, {0.1f, 0.1f, 0.1f}, id);
    b_.add(Shape::kFrustum, {x, y, z0 + 0.03}, {r, 0.03, h}, 0, kTrafficCone, Texture::kConeStripes, orange, id);
  }

  void barrier(double x, double y, double z0, double yaw, bool plastic) {
    const uint16_t id = b_.new_instance();
    const Rgb col = plastic ? Rgb{0.9f, 0.35f, 0.08f} : jitter(rng_, {0.72f, 0.72f, 0.70f}, 0.05);
    const Texture tex = plastic || rng_.chance(0.5) ? Texture::kBarrierStripes : Texture::kPlain;
    b_.box(x, y, z0, 1.9, 0.55, 0.45, yaw, kBarrier, tex, col, id);
    b_.box(x, y, z0 + 0.45, 1.9, 0.3, rng_.uniform(0.35, 0.5), yaw, kBarrier, tex, col, id);
  }

  void lay_out_construction() {
    if (!has_construction_) return;
    const int side = construction_side_;
    const double strip = side > 0 ? park_left_ : park_right_;
    // In the parking strip when there is one (the road narrows), else along the kerb.
    const bool on_road = strip > 0;
    const double y_line = on_road ? side * (kerb(side) - strip + 0.4) : side * (kerb(side) + 0.35);
    const double z0 = on_road ? 0.0 : sidewalk_height_;
    const double mid = construction_x0_ + (construction_x1_ - construction_x0_) * rng_.uniform(0.3, 0.6);
    for (double x = construction_x0_; x < mid; x += rng_.uniform(1.2, 2.5)) cone(x, y_line, z0);
    const bool plastic = rng_.chance(0.4);
    for (double x = mid + 1; x + 1 < construction_x1_; x += 2.0) {
      barrier(x, y_line + side * (on_road ? 0.6 : 0.2), z0, 0, plastic);
      if (on_road && rng_.chance(0.3)) cone(x, y_line - side * 0.2, z0);
    }
  }

  void lay_out_stray_cones() {
    // A few cones left by the kerb (road works, parking), so even small sets contain the class.
    const int n = static_cast<int>(rng_.integer(0, 4));
    for (int i = 0; i < n; ++i) {
      const int side = rng_.chance(0.5) ? 1 : -1;
      const double x = rng_.uniform(x_lo_ * 0.5, x_hi_ * 0.6);
      if (near_cross(x, x, 1) || near_tree(side, x, 1.0)) continue;
      cone(x, side * (kerb(side) + rng_.uniform(0.25, 0.6)), sidewalk_height_);
    }
  }

  void lay_out_median() {
    // Sometimes a line of concrete barriers splits the directions for a while.
    if (!rng_.chance(0.15)) return;
    const double len = rng_.uniform(20, 60);
    const double x0 = rng_.uniform(x_lo_ * 0.5, x_hi_ * 0.6);
    for (double x = x0; x < x0 + len; x += 2.0) {
      if (near_cross(x - 1, x + 1, 3)) continue;
      barrier(x, 0, 0, 0, false);
    }
  }

  void lay_out_light() {
    const double az = rng_.uniform(0, 2 * kPi), el = rng_.uniform(0.35, 1.15);
    scene_.sun = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
    scene_.ambient = rng_.uniform(0.32, 0.5);
    scene_.grass = jitter(rng_, {0.30f, 0.45f, 0.18f}, 0.2);
    scene_.scene_to_global = {Mat3::rot_z(rng_.uniform(-kPi, kPi)),
                              {rng_.uniform(-2000, 2000), rng_.uniform(-2000, 2000), 0}};
  }

  const SceneSpec& spec_;
  Scene& scene_;
  Rng rng_;
  Builder b_;
  Style style_ = Style::kUrban;
  StyleParams sp_{};
  double lane_width_ = 3.3, park_right_ = 0, park_left_ = 0, sidewalk_height_ = 0.15;
  int n_right_ = 1, n_left_ = 1, ego_lane_ = 0;
  double travel_ = 0, x_lo_ = -100, x_hi_ = 100;
  bool has_construction_ = false;
  int construction_side_ = -1;
  double construction_x0_ = 0, construction_x1_ = 0;
  std::vector<double> tree_x_[2];
};

}  // namespace

uint8_t GroundLayout::classify(double x, double y) const {
  for (const CrossStreet& c : cross) {
    if (std::abs(x - c.x) >= c.half_width) continue;
    // Zebra crossing over the cross street just beyond the main street's sidewalks.
    const double d = y > 0 ? y - (road_left + sidewalk_left) : (road_right - sidewalk_right) - y;
    if (d > 0.5 && d < 3.5 && positive_mod(x - c.x + c.half_width, 1.0) < 0.5) return kLaneMarking;
    return kRoad;
  }
  if (y < road_right || y > road_left) return kTerrain;
  for (const CrossStreet& c : cross) {  // zebra crossings over the main road beside intersections
    const double d = std::abs(x - c.x) - c.half_width;
    if (d > 0.8 && d < 3.8) return positive_mod(y - road_right, 1.0) < 0.5 ? kLaneMarking : kRoad;
  }
  constexpr double kHalfLine = 0.075;
  if (std::abs(y - center_line) < kHalfLine * (center_solid ? 1.5 : 1.0) &&
      (center_solid || positive_mod(x, dash_period) < dash_length))
    return kLaneMarking;
  for (double ly : dashed_lines)
    if (std::abs(y - ly) < kHalfLine && positive_mod(x, dash_period) < dash_length) return kLaneMarking;
  for (double ly : edge_lines)
    if (std::abs(y - ly) < kHalfLine) return kLaneMarking;
  return kRoad;
}

Rigid EgoTrack::pose(double t) const {
  const double phase = sway_frequency * t + sway_phase;
  const double y = y0 + sway_amplitude * std::sin(phase);
  const double vy = sway_amplitude * sway_frequency * std::cos(phase);
  const double yaw = speed > 0.1 ? std::atan2(vy, speed) : 0.0;
  return {Mat3::rot_z(yaw), {x0 + speed * t, y, 0}};
}

Scene build_scene(const SceneSpec& spec) {
  Scene scene;
  StreetBuilder(spec, scene).build();
  return scene;
}

}  // namespace limoe::data::synthetic

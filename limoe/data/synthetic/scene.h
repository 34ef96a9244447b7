// Procedural street scenes: the layout of one scene (road, sidewalks, buildings, vegetation,
// street furniture, parked and moving road users) and the ego vehicle's drive through it.
// Not for: ray casting (tracer.h) or sensors (lidar.h, camera.h).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "limoe/data/synthetic/geometry.h"

namespace limoe::data::synthetic {

// How a surface is coloured by the camera (the LiDAR only uses class and reflectivity).
enum class Texture : uint8_t {
  kPlain,
  kTiles,       // sidewalk slabs
  kFacade,      // walls with rows of windows
  kRoof,
  kFoliage,
  kBark,
  kMetal,
  kPaint,       // vehicle body
  kCabin,       // vehicle greenhouse: glass sides, painted roof
  kTyre,
  kCloth,
  kSkin,
  kConeStripes,
  kBarrierStripes,
  kSlats,       // fences
  kSign,        // coloured face with a white rim, grey back
};

// One solid of the scene: a primitive with its semantics and appearance. Moving objects are
// posed at time t as prim.center + velocity * t (straight constant-speed tracks).
struct SceneObject {
  Primitive prim;
  Vec3 velocity;
  uint8_t raw_class = 0;
  uint16_t instance = 0;  // 0 for stuff; shared by the parts of one thing
  Texture texture = Texture::kPlain;
  std::array<float, 3> albedo{0.5f, 0.5f, 0.5f};  // linear-ish RGB in [0, 1]
  float reflectivity = 0.2f;
  uint32_t pattern = 0;   // per-object texture variation (window grid, stripes ...)
};

struct CrossStreet {
  double x = 0;           // centre line position along the main street
  double half_width = 5;  // asphalt half width
};

// The flat ground z = 0: the main road along x, cross streets along y, markings, and terrain
// everywhere else (sidewalks and buildings stand on it as solids).
struct GroundLayout {
  double road_right = -5, road_left = 5;  // y of the kerbs (road_right < 0 < road_left)
  double center_line = 0;
  bool center_solid = true;
  std::vector<double> dashed_lines;       // lane separators
  std::vector<double> edge_lines;         // solid lines beside parking strips
  std::vector<CrossStreet> cross;
  double dash_length = 3, dash_period = 9;
  double sidewalk_right = 3, sidewalk_left = 3;  // widths, for the cross-street crossings

  // Raw class of the ground at (x, y): kRoad, kLaneMarking or kTerrain.
  uint8_t classify(double x, double y) const;
};

// The ego drives along +x of the scene frame, swaying slightly inside its lane.
struct EgoTrack {
  double x0 = 0, y0 = -1.8, speed = 8;
  double sway_amplitude = 0.2, sway_frequency = 0.3, sway_phase = 0;
  // Ego frame (x forward, y left, z up, origin on the ground) -> scene frame at time t (s).
  Rigid pose(double t) const;
};

struct Scene {
  std::vector<SceneObject> objects;
  GroundLayout ground;
  EgoTrack ego;
  Vec3 sun{0.3, 0.2, 0.9};     // unit vector towards the sun
  double ambient = 0.4;
  std::array<float, 3> grass{0.30f, 0.45f, 0.18f};
  Rigid scene_to_global;       // where the street lies on the "map" (nuScenes global frame)
};

struct SceneSpec {
  uint64_t seed = 0;          // the scene's own seed (already mixed with the scene index)
  double duration = 4.5;      // seconds the ego drives (scans of one scene span this)
  double view_range = 90;     // the scene extends this far around the ego's whole path
};

// Deterministic in spec: same spec, same scene (our own RNG, no std:: distributions).
Scene build_scene(const SceneSpec& spec);

}  // namespace limoe::data::synthetic

// The raw class ids the synthetic world writes to disk (labels, masks, lidarseg, category.json)
// with their names, display colours and LiDAR reflectivities.
// Not for: training ids; configs/label_maps/synthetic.json maps raw -> train ids (LabelMap).
#pragma once

#include <array>
#include <cstdint>

namespace limoe::data::synthetic {

// Raw ids on disk. 0 = nothing / sky ("unlabeled"); moving cars and lane markings are kept apart
// on disk (as SemanticKITTI does) and merged by the label map.
enum RawClass : uint8_t {
  kUnlabeled = 0,
  kRoad = 1,
  kLaneMarking = 2,
  kSidewalk = 3,
  kTerrain = 4,
  kBuilding = 5,
  kFence = 6,
  kVegetation = 7,
  kTrunk = 8,
  kPole = 9,
  kTrafficSign = 10,
  kCar = 11,
  kMovingCar = 12,
  kTruck = 13,
  kPedestrian = 14,
  kCyclist = 15,
  kTrafficCone = 16,
  kBarrier = 17,
};
constexpr int kNumRawClasses = 18;

struct RawClassInfo {
  const char* name;           // raw name (category name in the nuScenes layout)
  std::array<uint8_t, 3> rgb; // display colour (BEV pictures, palette); not the rendered colour
  double reflectivity;        // mean LiDAR intensity in [0, 1] at normal incidence
  bool thing;                 // instance ids are written for things
};

// Indexed by raw id, 0..kNumRawClasses-1.
const RawClassInfo& raw_class_info(int raw_id);

}  // namespace limoe::data::synthetic

// The table of raw synthetic classes (names must match configs/label_maps/synthetic.json).
#include "limoe/data/synthetic/classes.h"

#include <stdexcept>
#include <string>

namespace limoe::data::synthetic {
namespace {

// Reflectivities follow the usual ordering of real scans: retro-reflective signs and cones
// brightest, lane paint above asphalt, dark tyres/glass low.
constexpr RawClassInfo kTable[kNumRawClasses] = {
    {"unlabeled", {0, 0, 0}, 0.0, false},
    {"road", {128, 64, 128}, 0.12, false},
    {"lane-marking", {255, 255, 255}, 0.55, false},
    {"sidewalk", {244, 35, 232}, 0.22, false},
    {"terrain", {152, 251, 152}, 0.30, false},
    {"building", {200, 200, 200}, 0.25, false},
    {"fence", {190, 153, 153}, 0.35, false},
    {"vegetation", {107, 142, 35}, 0.40, false},
    {"trunk", {150, 90, 40}, 0.28, false},
    {"pole", {0, 230, 200}, 0.30, false},
    {"traffic-sign", {220, 220, 0}, 0.90, false},
    {"car", {60, 100, 255}, 0.20, true},
    {"moving-car", {0, 200, 255}, 0.20, true},
    {"truck", {160, 70, 255}, 0.25, true},
    {"pedestrian", {220, 20, 60}, 0.18, true},
    {"cyclist", {255, 120, 190}, 0.22, true},
    {"traffic-cone", {255, 140, 0}, 0.75, true},
    {"barrier", {250, 210, 90}, 0.45, true},
};

}  // namespace

const RawClassInfo& raw_class_info(int raw_id) {
  if (raw_id < 0 || raw_id >= kNumRawClasses)
    throw std::out_of_range("synthetic raw class id " + std::to_string(raw_id) + " out of range");
  return kTable[raw_id];
}

}  // namespace limoe::data::synthetic

// The keys of stage 1's SuperFlow paradigm ("pretrain.paradigm": "superflow", "pretrain.superflow")
// and where a view's superpixels come from. Not for: building batches (superflow_batch.h) or the
// loss terms (stages/losses/superflow_loss.h).
#pragma once

#include <cstdint>
#include <string>

#include "limoe/config/config.h"
#include "stages/losses/superflow_loss.h"

namespace limoe::stages {

enum class Paradigm { kSlidr, kSuperflow };
// "slidr" | "superflow"; anything else throws naming the value.
Paradigm parse_paradigm(const std::string& name);

enum class SuperpixelSource {
  kSlic,       // per-image SLIC segments (SLidR); ids of different images never meet
  kClassMask,  // one superpixel per class of the camera's class mask, the same id in every
               // camera of a scan and in every frame (SuperFlow's view-consistent superpixels)
};

// "pretrain.superflow": {"superpixels": "class_mask" | "slic", "sweeps": 2 (earlier LiDAR sweeps in
// the dense cloud), "frame_step": 1 (key frames between the key frame and its neighbours),
// "weights": {"spatial": 1, "d2s": 1, "temporal": 1}}. Unknown keys are errors. The temporal term
// ties superpixels across frames by id, so it needs "class_mask": with "slic" its weight must be 0
// (then no neighbour frame is read at all).
struct SuperflowConfig {
  SuperpixelSource superpixels = SuperpixelSource::kClassMask;
  int64_t sweeps = 2;
  int64_t frame_step = 1;
  losses::SuperflowWeights weights;

  bool uses_neighbours() const { return weights.temporal > 0; }
  static SuperflowConfig read(config::ConfigObject obj);
};

}  // namespace limoe::stages

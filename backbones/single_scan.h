// One scan fed to a net as a batch of one (every batch_index 0): what benches, export fixtures and
// tests run a backbone on. Not for: batches from the data loader (BackboneInput::from_batch).
#pragma once

#include <ATen/ATen.h>

#include "backbones/backbone.h"

namespace limoe::backbones {

// points: [P, 4] float32 (x, y, z, intensity) of one scan.
inline BackboneInput single_scan_input(const at::Tensor& points) {
  BackboneInput in;
  in.points = points;
  in.batch_index = at::zeros({points.size(0)}, at::kLong);
  in.batch_size = 1;
  return in;
}

}  // namespace limoe::backbones

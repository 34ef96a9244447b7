// SuperFlow's view-consistency alignment (docs/architecture.md §12): superpixels that are the
// same across every camera of a scan, and across consecutive frames, because their id is a class
// of a per-pixel semantic mask (upstream: OpenSeeD prompted with the class names; here the
// `<image>.mask.png` masks the readers load, which the synthetic world writes) rather than a
// per-image SLIC segment number.
// Not for: SLIC superpixels (limoe/geometry/superpixels.h) or pooling (superpixel_pooling.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::stages {

// class_mask [h, w] int64 train ids in [0, num_classes] (num_classes = ignore / no class) ->
// [h, w] int64 superpixel ids, the same values: one superpixel per class and scan, spanning
// every camera that sees the class. Throws naming `source` when the mask is undefined (the camera
// has no class mask) or holds an id outside [0, num_classes].
at::Tensor class_superpixels(const at::Tensor& class_mask, int64_t num_classes, const std::string& source);

// Offsets that put every view of scan b into the id space [b·S, (b+1)·S), S = ids_per_scan, so
// that one class is one row of k and q for all of that scan's cameras (per-view SLIC ids get
// separate ranges instead: global_superpixel_offsets). views_per_scan[b] = cameras of scan b;
// returns one offset per view, in order.
std::vector<int64_t> view_consistent_offsets(const std::vector<int64_t>& views_per_scan, int64_t ids_per_scan);

}  // namespace limoe::stages

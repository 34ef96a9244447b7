// Label-efficient training subsets drawn as SLidR draws them, for either layout: the scan ids a
// 1/5/10/25 % run keeps. Not for: writing or reading split files (splits.h) or scene lists
// (nuscenes_splits.h).
#pragma once

#include <string>
#include <vector>

#include "limoe/data/dataset.h"

namespace limoe::data {

struct FractionSplit {
  std::vector<std::string> ids;  // scan ids kept (KITTI "SS/NNNNNN", nuScenes sample tokens)
  size_t total = 0;              // scans of the whole split
  size_t scenes_kept = 0, scenes_total = 0;  // nuScenes only
};

// `split`: "all", a KITTI split (train / val / test sequences) or a built-in nuScenes split
// (nuscenes_splits.h). KITTI: the split's scan ids sorted, every k-th from the first (SLidR's
// sorted(files)[::k]). nuScenes: the split's scenes in scene.json order, SLidR's every k-th scene
// (slidr_scene_fraction) with all their key frames. k = round(100 / percent). Throws naming the
// root when the split selects nothing.
FractionSplit label_fraction(const DatasetSpec& spec, const std::string& split, double percent);

}  // namespace limoe::data

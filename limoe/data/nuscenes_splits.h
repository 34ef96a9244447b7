// The official nuScenes scene splits (configs/splits/nuscenes/<split>.txt: scene names from the
// devkit and SLidR) and SLidR's label-efficient scene fractions, applied to a nuScenes root.
// Not for: reading the tables of a version (nuscenes_tables.h) or split files of scan ids (splits.h).
#pragma once

#include <string>
#include <vector>

namespace limoe::data {

// The built-in split names, in docs order: train val test (v1.0-trainval / v1.0-test), mini_train
// mini_val (v1.0-mini), slidr_mini_train slidr_mini_val (SLidR's 600 / 100 scenes of train).
const std::vector<std::string>& nuscenes_split_names();
bool is_nuscenes_split_name(const std::string& split);

// The scene names of a built-in split, from <dir>/<split>.txt in $LIMOE_SPLITS_DIR,
// <source>/configs/splits/nuscenes or <prefix>/share/limoe/configs/splits/nuscenes. Throws naming
// the file for a malformed line (not "scene-" + 4 digits) or a repeated name, and names the known
// splits for an unknown one.
std::vector<std::string> nuscenes_split_scenes(const std::string& split);

// The single v1.0-* table folder name under `root`; throws naming root when none or several.
std::string find_nuscenes_version(const std::string& root);

struct NuSceneRecord {
  std::string token, name;
};

// scene.json of a table folder, in file order (the order SLidR counts scenes in). Throws naming
// the file when it is missing or a record lacks token/name.
std::vector<NuSceneRecord> read_nuscenes_scenes(const std::string& table_dir);

// Sample tokens of sample.json (file order) whose scene's name is in `scene_names`.
std::vector<std::string> nuscenes_samples_in_scenes(const std::string& table_dir,
                                                    const std::vector<std::string>& scene_names);

// SLidR's fraction of a scene list (its `dataset_skip_step` rule, downstream/dataloader_nuscenes.py):
// with k = round(100 / percent), counting the scenes from 1 in the given order, keep scene i when
// i % k == 0, i.e. 0-based indices k-1, 2k-1, ... (1 % of 700 train scenes: 7 scenes). At least one
// scene when `scenes` is not empty. percent in (0, 100].
std::vector<std::string> slidr_scene_fraction(const std::vector<std::string>& scenes, double percent);

}  // namespace limoe::data

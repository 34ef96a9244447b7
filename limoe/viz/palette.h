// Class colour palettes for pictures and coloured point clouds: the published SemanticKITTI and
// nuScenes colour tables for their label maps, generated distinct colours for any other map.
// Not for: drawing (bev.h) or writing files (limoe/io/prediction_files.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>
#include <vector>

#include "limoe/data/label_map.h"

namespace limoe::viz {

using Rgb = std::array<uint8_t, 3>;

// One colour per train class 0..C-1 of `labels`, then the ignore colour at index C.
// "semantickitti": semantic-kitti-api's color_map of each class's raw id (BGR in the YAML, RGB
// here); "nuscenes": Robo3D nuscenes.yaml's color_map; anything else: evenly spread hues.
std::vector<Rgb> class_palette(const data::LabelMap& labels);
// `num_classes` generated colours (golden-angle hues, alternating brightness) + ignore.
std::vector<Rgb> generated_palette(int64_t num_classes);

// ids: [N] integer train ids in [0, palette.size()). Returns [N, 3] uint8 colours; an id outside
// the palette throws naming it.
at::Tensor colourize(const at::Tensor& ids, const std::vector<Rgb>& palette);

// The error-map colours of the paper's qualitative figures: correct points grey, wrong ones red,
// points whose target is `ignore_index` light grey. pred, target: [N] int64. Returns [N, 3] uint8.
at::Tensor error_colours(const at::Tensor& pred, const at::Tensor& target, int64_t ignore_index);

inline constexpr Rgb kCorrectGrey{150, 150, 150};
inline constexpr Rgb kWrongRed{230, 25, 25};
inline constexpr Rgb kIgnoredGrey{215, 215, 215};

}  // namespace limoe::viz

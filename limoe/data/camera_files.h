// Filling a Camera from its files: the RGB image, its optional class mask, or just its size.
// Not for: calibration (each reader computes K and lidar_to_cam) or image decoding (image_io.h).
#pragma once

#include "limoe/data/label_map.h"
#include "limoe/data/scan.h"

namespace limoe::data {

// Reads camera.image_path into camera.image and sets width/height. When the camera already has a
// size (from the tables) the image must match it. When "<stem>.mask.png" exists beside the image,
// its raw ids are mapped through `labels` into camera.class_mask. Throws naming the file.
void load_camera_pixels(Camera& camera, const LabelMap& labels);

// Checks that camera.image_path exists and, when the camera has no size yet, reads it from the
// file header without decoding.
void load_camera_size(Camera& camera);

}  // namespace limoe::data

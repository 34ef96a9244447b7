// Camera image + class mask loading shared by the KITTI and nuScenes readers.
#include "limoe/data/camera_files.h"

#include <ATen/ATen.h>

#include <filesystem>
#include <stdexcept>

#include "limoe/data/file_bytes.h"
#include "limoe/data/image_io.h"

namespace limoe::data {

void load_camera_pixels(Camera& c, const LabelMap& labels) {
  c.image = read_image_rgb(c.image_path);
  const int64_t h = c.image.size(0), w = c.image.size(1);
  if ((c.width > 0 && c.width != w) || (c.height > 0 && c.height != h))
    throw std::runtime_error(c.image_path + ": camera image is " + std::to_string(w) + "x" + std::to_string(h) +
                             " but its metadata says " + std::to_string(c.width) + "x" + std::to_string(c.height));
  c.width = w;
  c.height = h;
  const std::string mask = mask_path_for_image(c.image_path);
  std::error_code ec;
  if (!std::filesystem::exists(mask, ec)) return;
  const at::Tensor raw = read_mask_png(mask);
  if (raw.size(0) != h || raw.size(1) != w)
    throw std::runtime_error(mask + ": class mask is " + std::to_string(raw.size(1)) + "x" +
                             std::to_string(raw.size(0)) + " but its image is " + std::to_string(w) + "x" +
                             std::to_string(h));
  c.class_mask = labels.map(raw.reshape({-1}), mask).reshape({h, w});
}

void load_camera_size(Camera& c) {
  require_file(c.image_path, "camera image");
  if (c.width > 0 && c.height > 0) return;
  const ImageSize size = read_image_size(c.image_path);
  c.width = size.width;
  c.height = size.height;
}

}  // namespace limoe::data

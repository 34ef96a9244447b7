// Reading and writing camera images and per-pixel class masks (PNG/JPEG through OpenCV).
// Not for: mapping mask ids to train ids (LabelMap does that) or any image augmentation.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>

namespace limoe::data {

// Returns [H, W, 3] uint8 RGB. Palette, grey and 16-bit images are expanded/reduced to 8-bit RGB.
// Throws naming the file when it is missing or cannot be decoded.
at::Tensor read_image_rgb(const std::string& path);

// Returns [H, W] int64 raw ids from an 8- or 16-bit single-channel PNG (values kept as stored).
// Throws naming the file when it is missing, undecodable or has colour channels.
at::Tensor read_mask_png(const std::string& path);

struct ImageSize {
  int64_t width = 0;
  int64_t height = 0;
};

// Size of a PNG or JPEG from its header, without decoding the pixels. Throws naming the file when
// it is cut off (no PNG IEND chunk / JPEG end-of-image marker at its end) or larger than any
// camera (8192 pixels a side), as read_image_rgb does.
ImageSize read_image_size(const std::string& path);

// rgb: [H, W, 3] uint8. Written atomically as PNG.
void write_image_png(const std::string& path, const at::Tensor& rgb);

// mask: [H, W] integer ids in [0, 65535]. Written atomically as an 8-bit PNG when every id
// fits in a byte, else as a 16-bit PNG.
void write_mask_png(const std::string& path, const at::Tensor& mask);

// Where the class mask of an image lives: "<image path without extension>.mask.png".
std::string mask_path_for_image(const std::string& image_path);

}  // namespace limoe::data

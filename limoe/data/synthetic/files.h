// Small output helpers shared by the synthetic dataset writers: PNG encoding, atomic binary
// files, deterministic nuScenes-style tokens and KITTI file stems.
// Not for: general image I/O (image_io.h) or reading anything back.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::data::synthetic {

// rgb: H * W * 3 bytes (RGB). Returns the bytes of a PNG file.
std::vector<uint8_t> encode_png_rgb(const std::vector<uint8_t>& rgb, int width, int height);
// gray: H * W bytes. Returns the bytes of a single-channel 8-bit PNG file.
std::vector<uint8_t> encode_png_gray(const std::vector<uint8_t>& gray, int width, int height);

// Writes `size` bytes to `path` through a temporary file + rename (creates parent folders).
void write_binary_atomically(const std::string& path, const void* data, size_t size);

// 32 lowercase hex characters, a pure function of (seed, kind, a, b).
std::string make_token(uint64_t seed, const std::string& kind, int64_t a, int64_t b = 0);

// "000123"
std::string six_digits(int64_t i);

}  // namespace limoe::data::synthetic

// PNG encoding through OpenCV (fast zlib level: the writers are on the generation hot path),
// atomic binary writes through limoe::io, and hashed tokens.
#include "limoe/data/synthetic/files.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <stdexcept>

#include "limoe/data/synthetic/rng.h"
#include "limoe/io/atomic_file.h"

namespace limoe::data::synthetic {
namespace {

std::vector<uint8_t> encode(const cv::Mat& m, const char* what) {
  std::vector<uint8_t> out;
  const std::vector<int> params{cv::IMWRITE_PNG_COMPRESSION, 1};
  if (!cv::imencode(".png", m, out, params)) throw std::runtime_error(std::string("PNG encoding of the ") + what + " failed");
  return out;
}

}  // namespace

std::vector<uint8_t> encode_png_rgb(const std::vector<uint8_t>& rgb, int width, int height) {
  if (rgb.size() != static_cast<size_t>(width) * height * 3)
    throw std::invalid_argument("encode_png_rgb: buffer size does not match " + std::to_string(width) + "x" +
                                std::to_string(height) + "x3");
  cv::Mat bgr(height, width, CV_8UC3);  // OpenCV writes BGR
  for (size_t i = 0, n = static_cast<size_t>(width) * height; i < n; ++i) {
    bgr.data[i * 3 + 0] = rgb[i * 3 + 2];
    bgr.data[i * 3 + 1] = rgb[i * 3 + 1];
    bgr.data[i * 3 + 2] = rgb[i * 3 + 0];
  }
  return encode(bgr, "camera image");
}

std::vector<uint8_t> encode_png_gray(const std::vector<uint8_t>& gray, int width, int height) {
  if (gray.size() != static_cast<size_t>(width) * height)
    throw std::invalid_argument("encode_png_gray: buffer size does not match " + std::to_string(width) + "x" +
                                std::to_string(height));
  const cv::Mat m(height, width, CV_8UC1, const_cast<uint8_t*>(gray.data()));
  return encode(m, "class mask");
}

void write_binary_atomically(const std::string& path, const void* data, size_t size) {
  io::write_file_atomically(path, [&](std::ostream& os) {
    os.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  });
}

std::string make_token(uint64_t seed, const std::string& kind, int64_t a, int64_t b) {
  uint64_t k = 1469598103934665603ull;  // FNV-1a of the kind keeps kinds apart
  for (unsigned char ch : kind) k = (k ^ ch) * 1099511628211ull;
  const uint64_t h1 = hash_keys(seed, k, static_cast<uint64_t>(a), static_cast<uint64_t>(b));
  const uint64_t h2 = mix64(h1 ^ 0x6E75536365E35ull);
  char buf[33];
  std::snprintf(buf, sizeof(buf), "%016llx%016llx", static_cast<unsigned long long>(h1),
                static_cast<unsigned long long>(h2));
  return buf;
}

std::string six_digits(int64_t i) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06lld", static_cast<long long>(i));
  return buf;
}

}  // namespace limoe::data::synthetic

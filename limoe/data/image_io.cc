// Image and mask I/O over OpenCV's codecs, plus a header-only size probe for PNG/JPEG.
#include "limoe/data/image_io.h"

#include <ATen/ATen.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "limoe/data/file_bytes.h"

namespace limoe::data {
namespace {

void check_image_side(const std::vector<uint8_t>& bytes, const std::string& path, const std::string& what);
void check_image_complete(const std::vector<uint8_t>& bytes, const std::string& path, const std::string& what);

// Decoding from our own byte buffer (instead of cv::imread) lets a missing file and an
// undecodable one give different messages.
cv::Mat decode(const std::string& path, int flags, const std::string& what) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, what);
  if (bytes.empty()) throw std::runtime_error(path + ": " + what + " is empty");
  check_image_side(bytes, path, what);
  check_image_complete(bytes, path, what);
  cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<uint8_t*>(bytes.data()));
  cv::Mat img;
  try {
    img = cv::imdecode(buf, flags);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": cannot decode " + what + ": " + e.what());
  }
  if (img.empty())
    throw std::runtime_error(path + ": cannot decode " + what + " (corrupt or not a PNG/JPEG)");
  return img;
}

uint32_t be32(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | uint32_t(p[3]);
}

// Width and height from a PNG IHDR or the first JPEG start-of-frame, without decoding.
ImageSize image_size_of_bytes(const std::vector<uint8_t>& b, const std::string& path) {
  static const uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() >= 24 && std::memcmp(b.data(), kPng, 8) == 0 && std::memcmp(b.data() + 12, "IHDR", 4) == 0)
    return {be32(b.data() + 16), be32(b.data() + 20)};
  if (b.size() >= 4 && b[0] == 0xFF && b[1] == 0xD8) {
    // Walk the JPEG markers to the first start-of-frame (SOF0..SOF15 except DHT/JPG/DAC).
    size_t i = 2;
    while (i + 9 < b.size()) {
      if (b[i] != 0xFF) break;
      const uint8_t marker = b[i + 1];
      if (marker == 0xFF) { ++i; continue; }
      const size_t len = (size_t(b[i + 2]) << 8) | b[i + 3];
      if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
        const int64_t h = (int64_t(b[i + 5]) << 8) | b[i + 6];
        const int64_t w = (int64_t(b[i + 7]) << 8) | b[i + 8];
        return {w, h};
      }
      i += 2 + len;
    }
    throw std::runtime_error(path + ": JPEG has no readable frame header");
  }
  throw std::runtime_error(path + ": not a PNG or JPEG image (cannot read its size)");
}

// The largest camera image side decoded (nuScenes 1600 x 900, KITTI 1242 x 375; the same bound as
// the tools' --image-width/height): a larger header is refused before OpenCV allocates the pixels.
constexpr int64_t kMaxImageSide = 8192;

void check_image_side(const std::vector<uint8_t>& bytes, const std::string& path, const std::string& what) {
  ImageSize size{};
  try {
    size = image_size_of_bytes(bytes, path);
  } catch (const std::runtime_error&) {
    return;  // no readable header: imdecode says what is wrong
  }
  if (size.width < 1 || size.height < 1 || size.width > kMaxImageSide || size.height > kMaxImageSide)
    throw std::runtime_error(path + ": " + what + " is " + std::to_string(size.width) + " x " + std::to_string(size.height) +
                             " pixels; expected 1 to " + std::to_string(kMaxImageSide) + " per side");
}

// A cut-off file (an interrupted copy or download) still has a readable header, and libjpeg
// decodes what is there and greys out the rest with only a warning on stderr. So a PNG must hold
// its IEND chunk and a JPEG its end-of-image marker (FF D9) near the end: inside the entropy-coded
// data a 0xFF byte is always followed by 0x00, so FF D9 is only ever the real marker. Trailing
// bytes after the end (some cameras pad) are allowed up to kImageTailSearch.
constexpr size_t kImageTailSearch = 4096;

void check_image_complete(const std::vector<uint8_t>& bytes, const std::string& path, const std::string& what) {
  static const uint8_t kPng[4] = {0x89, 'P', 'N', 'G'};
  const bool png = bytes.size() >= 4 && std::memcmp(bytes.data(), kPng, 4) == 0;
  const bool jpeg = bytes.size() >= 2 && bytes[0] == 0xFF && bytes[1] == 0xD8;
  if (!png && !jpeg) return;  // imdecode says what is wrong
  const uint8_t* end_mark = png ? reinterpret_cast<const uint8_t*>("IEND") : reinterpret_cast<const uint8_t*>("\xFF\xD9");
  const size_t mark_size = png ? 4 : 2;
  const size_t from = bytes.size() > kImageTailSearch ? bytes.size() - kImageTailSearch : 2;
  const auto tail_begin = bytes.begin() + static_cast<std::ptrdiff_t>(from);
  if (std::search(tail_begin, bytes.end(), end_mark, end_mark + mark_size) == bytes.end())
    throw std::runtime_error(path + ": " + what + " is truncated (" + std::to_string(bytes.size()) + " bytes and no " +
                             (png ? "PNG IEND chunk" : "JPEG end-of-image marker FF D9") +
                             " at its end): the file was cut off; copy it again");
}

void encode_and_write(const std::string& path, const cv::Mat& img) {
  std::vector<uint8_t> out;
  if (!cv::imencode(".png", img, out)) throw std::runtime_error(path + ": PNG encoding failed");
  write_file_atomic(path, out.data(), out.size());
}

}  // namespace

at::Tensor read_image_rgb(const std::string& path) {
  const cv::Mat bgr = decode(path, cv::IMREAD_COLOR, "image");
  if (bgr.type() != CV_8UC3) throw std::runtime_error(path + ": image did not decode to 8-bit colour");
  at::Tensor out = at::empty({bgr.rows, bgr.cols, 3}, at::kByte);
  cv::Mat rgb(bgr.rows, bgr.cols, CV_8UC3, out.data_ptr<uint8_t>());
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return out;
}

at::Tensor read_mask_png(const std::string& path) {
  const cv::Mat m = decode(path, cv::IMREAD_UNCHANGED, "class mask");
  if (m.channels() != 1)
    throw std::runtime_error(path + ": class mask must be a single-channel PNG of raw ids, got " +
                             std::to_string(m.channels()) + " channels");
  at::Tensor out = at::empty({m.rows, m.cols}, at::kLong);
  int64_t* dst = out.data_ptr<int64_t>();
  if (m.depth() == CV_8U) {
    for (int r = 0; r < m.rows; ++r) {
      const uint8_t* src = m.ptr<uint8_t>(r);
      for (int c = 0; c < m.cols; ++c) *dst++ = src[c];
    }
  } else if (m.depth() == CV_16U) {
    for (int r = 0; r < m.rows; ++r) {
      const uint16_t* src = m.ptr<uint16_t>(r);
      for (int c = 0; c < m.cols; ++c) *dst++ = src[c];
    }
  } else {
    throw std::runtime_error(path + ": class mask must be 8- or 16-bit");
  }
  return out;
}

ImageSize read_image_size(const std::string& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, "image");
  const ImageSize size = image_size_of_bytes(bytes, path);
  check_image_side(bytes, path, "image");
  check_image_complete(bytes, path, "image");
  return size;
}

void write_image_png(const std::string& path, const at::Tensor& rgb) {
  if (!rgb.defined() || rgb.dim() != 3 || rgb.size(2) != 3 || rgb.scalar_type() != at::kByte)
    throw std::runtime_error(path + ": image to write must be [H, W, 3] uint8");
  at::Tensor src = rgb.contiguous();
  cv::Mat view(static_cast<int>(src.size(0)), static_cast<int>(src.size(1)), CV_8UC3, src.data_ptr<uint8_t>());
  cv::Mat bgr;
  cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
  encode_and_write(path, bgr);
}

void write_mask_png(const std::string& path, const at::Tensor& mask) {
  if (!mask.defined() || mask.dim() != 2 || at::isFloatingType(mask.scalar_type()))
    throw std::runtime_error(path + ": mask to write must be [H, W] integer ids");
  at::Tensor m = mask.to(at::kLong).contiguous();
  const int rows = static_cast<int>(m.size(0)), cols = static_cast<int>(m.size(1));
  const int64_t* src = m.data_ptr<int64_t>();
  int64_t lo = 0, hi = 0;
  for (int64_t i = 0; i < m.numel(); ++i) { lo = std::min(lo, src[i]); hi = std::max(hi, src[i]); }
  if (lo < 0 || hi > 65535)
    throw std::runtime_error(path + ": mask ids must be in [0, 65535], got [" + std::to_string(lo) +
                             ", " + std::to_string(hi) + "]");
  cv::Mat out(rows, cols, hi < 256 ? CV_8UC1 : CV_16UC1);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const int64_t v = src[int64_t(r) * cols + c];
      if (hi < 256) out.at<uint8_t>(r, c) = static_cast<uint8_t>(v);
      else out.at<uint16_t>(r, c) = static_cast<uint16_t>(v);
    }
  encode_and_write(path, out);
}

std::string mask_path_for_image(const std::string& image_path) {
  std::filesystem::path p(image_path);
  p.replace_extension();
  return p.string() + ".mask.png";
}

}  // namespace limoe::data

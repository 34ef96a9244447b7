// Raw binary point/label readers. All formats are little-endian; so is every host we build for.
#include "limoe/data/point_file.h"

#include <ATen/ATen.h>

#include <cmath>
#include <algorithm>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "limoe/data/file_bytes.h"

namespace limoe::data {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "point files are little-endian");

at::Tensor read_float_records(const std::string& path, int64_t floats_per_point, const std::string& what) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, what);
  const size_t record = static_cast<size_t>(floats_per_point) * sizeof(float);
  if (bytes.size() % record != 0)
    throw std::runtime_error(path + ": truncated " + what + ": size " + std::to_string(bytes.size()) +
                             " bytes is not a multiple of " + std::to_string(record) + " (" +
                             std::to_string(floats_per_point) + " float32 per point)");
  const int64_t n = static_cast<int64_t>(bytes.size() / record);
  at::Tensor out = at::empty({n, floats_per_point}, at::kFloat);
  if (n > 0) std::memcpy(out.data_ptr<float>(), bytes.data(), bytes.size());
  const float* v = out.data_ptr<float>();
  for (int64_t i = 0; i < n * floats_per_point; ++i)
    if (!std::isfinite(v[i]))
      throw std::runtime_error(path + ": point " + std::to_string(i / floats_per_point) + " field " +
                               std::to_string(i % floats_per_point) + " is " +
                               (std::isnan(v[i]) ? "NaN" : "infinite") + " in " + what);
  const int64_t coordinate_fields = std::min<int64_t>(floats_per_point, 3);
  for (int64_t p = 0; p < n; ++p)
    for (int64_t f = 0; f < coordinate_fields; ++f) {
      const float value = v[p * floats_per_point + f];
      if (std::fabs(value) > kMaxPointCoordinate)
        throw std::runtime_error(far_point_message(path, p, static_cast<int>(f), value, what));
    }
  return out;
}

std::string far_point_message(const std::string& path, int64_t point, int axis, double value, const std::string& what) {
  std::ostringstream text;
  text << path << ": point " << point << " has " << "xyz"[axis] << " = " << value << " in " << what
       << "; expected |x|, |y|, |z| <= " << kMaxPointCoordinate
       << " m (no LiDAR measures that far: the file is corrupt or not a point file)";
  return text.str();
}

at::Tensor read_semantic_kitti_labels(const std::string& path, int64_t expected_count) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, "label file");
  if (bytes.size() % 4 != 0)
    throw std::runtime_error(path + ": truncated label file: size " + std::to_string(bytes.size()) +
                             " bytes is not a multiple of 4 (uint32 per point)");
  const int64_t n = static_cast<int64_t>(bytes.size() / 4);
  if (expected_count >= 0 && n != expected_count)
    throw std::runtime_error(path + ": label count " + std::to_string(n) + " != point count " +
                             std::to_string(expected_count));
  at::Tensor out = at::empty({n}, at::kLong);
  int64_t* dst = out.data_ptr<int64_t>();
  for (int64_t i = 0; i < n; ++i) {
    uint32_t v;
    std::memcpy(&v, bytes.data() + 4 * i, 4);
    dst[i] = static_cast<int64_t>(v & 0xFFFFu);  // low 16 bits: semantic; high: instance
  }
  return out;
}

at::Tensor read_uint8_labels(const std::string& path, int64_t expected_count) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, "lidarseg label file");
  const int64_t n = static_cast<int64_t>(bytes.size());
  if (expected_count >= 0 && n != expected_count)
    throw std::runtime_error(path + ": label count " + std::to_string(n) + " != point count " +
                             std::to_string(expected_count));
  at::Tensor out = at::empty({n}, at::kLong);
  int64_t* dst = out.data_ptr<int64_t>();
  for (int64_t i = 0; i < n; ++i) dst[i] = bytes[static_cast<size_t>(i)];
  return out;
}

}  // namespace limoe::data

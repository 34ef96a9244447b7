// Typed field decoding shared by the PCD and PLY readers.
#include "limoe/data/point_columns.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "limoe/data/point_file.h"

namespace limoe::data {
namespace {

template <typename T>
double load_as_double(const uint8_t* p, bool big_endian) {
  uint8_t b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));  // every host we build for is little-endian
  T v;
  std::memcpy(&v, b, sizeof(T));
  return static_cast<double>(v);
}

}  // namespace

size_t field_type_size(FieldType t) {
  switch (t) {
    case FieldType::kInt8: case FieldType::kUInt8: return 1;
    case FieldType::kInt16: case FieldType::kUInt16: return 2;
    case FieldType::kInt32: case FieldType::kUInt32: case FieldType::kFloat32: return 4;
    default: return 8;
  }
}

double decode_field(const uint8_t* p, FieldType t, bool big_endian) {
  switch (t) {
    case FieldType::kInt8: return load_as_double<int8_t>(p, big_endian);
    case FieldType::kUInt8: return load_as_double<uint8_t>(p, big_endian);
    case FieldType::kInt16: return load_as_double<int16_t>(p, big_endian);
    case FieldType::kUInt16: return load_as_double<uint16_t>(p, big_endian);
    case FieldType::kInt32: return load_as_double<int32_t>(p, big_endian);
    case FieldType::kUInt32: return load_as_double<uint32_t>(p, big_endian);
    case FieldType::kInt64: return load_as_double<int64_t>(p, big_endian);
    case FieldType::kUInt64: return load_as_double<uint64_t>(p, big_endian);
    case FieldType::kFloat32: return load_as_double<float>(p, big_endian);
    case FieldType::kFloat64: return load_as_double<double>(p, big_endian);
  }
  return 0.0;
}

bool is_intensity_field_name(const std::string& name) {
  std::string n = name;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return n == "intensity" || n == "reflectance" || n == "remission" || n == "scalar_intensity";
}

ColumnPick pick_columns(const std::vector<RecordField>& fields, const std::string& path) {
  ColumnPick p;
  for (size_t i = 0; i < fields.size(); ++i) {
    const std::string& n = fields[i].name;
    int* slot = n == "x" ? &p.x : n == "y" ? &p.y : n == "z" ? &p.z : n == "ring" ? &p.ring
              : is_intensity_field_name(n) ? &p.intensity : nullptr;
    if (!slot) continue;  // other fields (rgb, normals, timestamps...) are skipped
    if (*slot >= 0) throw std::runtime_error(path + ": field '" + n + "' appears twice (or two intensity fields)");
    if (fields[i].count != 1)
      throw std::runtime_error(path + ": field '" + n + "' has " + std::to_string(fields[i].count) + " values per point, expected 1");
    *slot = static_cast<int>(i);
  }
  if (p.x < 0 || p.y < 0 || p.z < 0) throw std::runtime_error(path + ": needs fields x, y and z (found none or only some)");
  return p;
}

ColumnBuilder::ColumnBuilder(std::string path, int64_t n, bool has_intensity, bool has_ring) : path_(std::move(path)) {
  out_.xyz = at::empty({n, 3}, at::kFloat);
  xyz_ = out_.xyz.data_ptr<float>();
  if (has_intensity) {
    out_.intensity = at::empty({n}, at::kFloat);
    intensity_ = out_.intensity.data_ptr<float>();
  }
  if (has_ring) {
    out_.ring = at::empty({n}, at::kLong);
    ring_ = out_.ring.data_ptr<int64_t>();
  }
}

void ColumnBuilder::set(int64_t i, double x, double y, double z, double intensity, double ring) {
  const double v[4] = {x, y, z, intensity};
  static const char* kNames[4] = {"x", "y", "z", "intensity"};
  for (int k = 0; k < (intensity_ ? 4 : 3); ++k) {
    // Checked on the double: converting a value beyond float's range to float is undefined.
    if (!std::isfinite(v[k]) || std::fabs(v[k]) > std::numeric_limits<float>::max())
      throw std::runtime_error(path_ + ": point " + std::to_string(i) + " has " +
                               (std::isnan(v[k]) ? "NaN" : "an infinite or out-of-float-range value") + " in " + kNames[k]);
    if (k < 3 && std::fabs(v[k]) > kMaxPointCoordinate)
      throw std::runtime_error(far_point_message(path_, i, k, v[k], "the point file"));
  }
  xyz_[3 * i] = static_cast<float>(x);
  xyz_[3 * i + 1] = static_cast<float>(y);
  xyz_[3 * i + 2] = static_cast<float>(z);
  if (intensity_) intensity_[i] = static_cast<float>(intensity);
  if (ring_) {
    if (!(ring >= 0) || ring != std::floor(ring) || ring > 1e9)
      throw std::runtime_error(path_ + ": point " + std::to_string(i) + " has ring " + std::to_string(ring) +
                               ", expected a non-negative integer");
    ring_[i] = static_cast<int64_t>(ring);
  }
}

PointColumns ColumnBuilder::finish() { return std::move(out_); }

void check_binary_point_count(int64_t n, size_t record_size, size_t have, const std::string& path, const std::string& what,
                              const std::string& unit) {
  // Compared by division: n * record_size can overflow for a header's count.
  if (n < 0 || (record_size > 0 && static_cast<uint64_t>(n) > have / record_size))
    throw std::runtime_error(path + ": truncated " + what + ": the header says " + std::to_string(n) + " " + unit + " of " +
                             std::to_string(record_size) + " bytes but the data holds " + std::to_string(have) + " bytes (" +
                             std::to_string(have / std::max<size_t>(record_size, 1)) + " " + unit + ")");
}

void check_ascii_point_count(int64_t n, size_t have, const std::string& path, const std::string& what, const std::string& unit) {
  // A row takes at least two characters (a value and its newline; the last may end the file). A
  // tighter bound would pre-empt the reader's own messages, which say which row falls short.
  const uint64_t most = (static_cast<uint64_t>(have) + 1) / 2;
  if (n < 0 || static_cast<uint64_t>(n) > most)
    throw std::runtime_error(path + ": truncated " + what + ": the header says " + std::to_string(n) + " " + unit +
                             " but the " + std::to_string(have) + " bytes of data can hold at most " + std::to_string(most) +
                             " rows");
}

PointColumns gather_binary_records(const uint8_t* data, int64_t n, size_t record_size,
                                   const std::vector<RecordField>& fields, const ColumnPick& pick,
                                   bool big_endian, const std::string& path) {
  ColumnBuilder b(path, n, pick.intensity >= 0, pick.ring >= 0);
  auto get = [&](const uint8_t* rec, int f) {
    return f < 0 ? 0.0 : decode_field(rec + fields[static_cast<size_t>(f)].offset, fields[static_cast<size_t>(f)].type, big_endian);
  };
  for (int64_t i = 0; i < n; ++i) {
    const uint8_t* rec = data + static_cast<size_t>(i) * record_size;
    b.set(i, get(rec, pick.x), get(rec, pick.y), get(rec, pick.z), get(rec, pick.intensity), get(rec, pick.ring));
  }
  return b.finish();
}

}  // namespace limoe::data

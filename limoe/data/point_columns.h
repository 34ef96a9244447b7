// What a single-scan file reader (pcd_reader.h, ply_reader.h, npy_reader.h) hands over: the
// columns it found, before they become a Scan (scan_file.h). Also the typed-field decoding the
// binary readers share. Not for: dataset layouts or label files.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace limoe::data {

struct PointColumns {
  at::Tensor xyz;        // [N, 3] float32
  at::Tensor intensity;  // [N] float32, undefined when the file has none
  at::Tensor ring;       // [N] int64 beam id, undefined when the file has none
};

// A scalar field type of a binary point format.
enum class FieldType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kInt64, kUInt64, kFloat32, kFloat64 };

size_t field_type_size(FieldType t);

// Reads one value of type t at p (little-endian unless big_endian) as double.
double decode_field(const uint8_t* p, FieldType t, bool big_endian);

// Field names that mean intensity in the formats we read: intensity, reflectance, remission,
// scalar_intensity (case-insensitive).
bool is_intensity_field_name(const std::string& name);

// One field of a record: PCD FIELDS/SIZE/TYPE/COUNT or a PLY vertex property (count 1).
struct RecordField {
  std::string name;
  FieldType type = FieldType::kFloat32;
  size_t count = 1;   // values of this field per point
  size_t offset = 0;  // byte offset in a binary record; value index in an ASCII row
};

// Which fields are x, y, z, intensity and ring (-1: absent). Throws naming `path` when x, y or z
// is missing, repeated or has count != 1.
struct ColumnPick {
  int x = -1, y = -1, z = -1, intensity = -1, ring = -1;
};
ColumnPick pick_columns(const std::vector<RecordField>& fields, const std::string& path);

// Collects points one at a time and checks them: x, y, z and intensity finite (and within float),
// |x|, |y|, |z| <= kMaxPointCoordinate (point_file.h: the rule of every point reader), ring a
// non-negative integer; an error names `path` and the point index.
class ColumnBuilder {
 public:
  ColumnBuilder(std::string path, int64_t n, bool has_intensity, bool has_ring);
  void set(int64_t i, double x, double y, double z, double intensity, double ring);
  PointColumns finish();

 private:
  std::string path_;
  PointColumns out_;
  float* xyz_ = nullptr;
  float* intensity_ = nullptr;
  int64_t* ring_ = nullptr;
};

// Refuse a header's point count before anything is allocated for it: n binary records of
// record_size bytes must fit in the `have` data bytes; n ASCII rows need at least two characters
// each. The error names `path` and says "truncated <what>: the header says <n> <unit> ...".
void check_binary_point_count(int64_t n, size_t record_size, size_t have, const std::string& path, const std::string& what,
                              const std::string& unit = "points");
void check_ascii_point_count(int64_t n, size_t have, const std::string& path, const std::string& what,
                             const std::string& unit = "points");

// Reads n binary records of record_size bytes from `data` (fields by byte offset).
PointColumns gather_binary_records(const uint8_t* data, int64_t n, size_t record_size,
                                   const std::vector<RecordField>& fields, const ColumnPick& pick,
                                   bool big_endian, const std::string& path);

}  // namespace limoe::data

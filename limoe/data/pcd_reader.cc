// read_pcd_file(): the PCD header, then binary records or ASCII rows.
#include "limoe/data/pcd_reader.h"

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "limoe/data/file_bytes.h"

namespace limoe::data {
namespace {

FieldType pcd_field_type(char type, size_t size, const std::string& path, const std::string& field) {
  if (type == 'F' && size == 4) return FieldType::kFloat32;
  if (type == 'F' && size == 8) return FieldType::kFloat64;
  if (type == 'I' && size == 1) return FieldType::kInt8;
  if (type == 'I' && size == 2) return FieldType::kInt16;
  if (type == 'I' && size == 4) return FieldType::kInt32;
  if (type == 'I' && size == 8) return FieldType::kInt64;
  if (type == 'U' && size == 1) return FieldType::kUInt8;
  if (type == 'U' && size == 2) return FieldType::kUInt16;
  if (type == 'U' && size == 4) return FieldType::kUInt32;
  if (type == 'U' && size == 8) return FieldType::kUInt64;
  throw std::runtime_error(path + ": field '" + field + "' has TYPE " + std::string(1, type) + " SIZE " +
                           std::to_string(size) + ", not a PCD scalar type");
}

std::vector<std::string> pcd_words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> w;
  for (std::string s; in >> s;) w.push_back(s);
  return w;
}

int64_t pcd_count(const std::string& word, const std::string& path, const std::string& key) {
  char* end = nullptr;
  const long long v = std::strtoll(word.c_str(), &end, 10);
  if (end == word.c_str() || *end != '\0' || v < 0)
    throw std::runtime_error(path + ": header " + key + " '" + word + "' is not a non-negative integer");
  return v;
}

}  // namespace

PointColumns read_pcd_file(const std::string& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, "PCD file");
  std::vector<std::string> names, types, sizes, counts;
  int64_t width = -1, height = 1, points = -1;
  std::string data_kind;
  size_t pos = 0;
  while (data_kind.empty()) {
    if (pos >= bytes.size()) throw std::runtime_error(path + ": PCD header ends before its DATA line");
    size_t eol = pos;
    while (eol < bytes.size() && bytes[eol] != '\n') ++eol;
    std::string line(bytes.begin() + static_cast<std::ptrdiff_t>(pos), bytes.begin() + static_cast<std::ptrdiff_t>(eol));
    pos = eol + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::vector<std::string> w = pcd_words(line);
    if (w.empty() || w[0][0] == '#') continue;
    const std::string key = w[0];
    const std::vector<std::string> rest(w.begin() + 1, w.end());
    if (key == "FIELDS") names = rest;
    else if (key == "SIZE") sizes = rest;
    else if (key == "TYPE") types = rest;
    else if (key == "COUNT") counts = rest;
    else if (key == "WIDTH" && rest.size() == 1) width = pcd_count(rest[0], path, key);
    else if (key == "HEIGHT" && rest.size() == 1) height = pcd_count(rest[0], path, key);
    else if (key == "POINTS" && rest.size() == 1) points = pcd_count(rest[0], path, key);
    else if (key == "DATA" && rest.size() == 1) data_kind = rest[0];
    else if (key == "VERSION" || key == "VIEWPOINT") continue;
    else throw std::runtime_error(path + ": unexpected PCD header line '" + line + "'");
  }
  if (names.empty()) throw std::runtime_error(path + ": PCD header has no FIELDS line");
  if (sizes.size() != names.size() || types.size() != names.size())
    throw std::runtime_error(path + ": PCD header lists " + std::to_string(names.size()) + " FIELDS but " +
                             std::to_string(sizes.size()) + " SIZE and " + std::to_string(types.size()) + " TYPE entries");
  if (!counts.empty() && counts.size() != names.size())
    throw std::runtime_error(path + ": PCD header COUNT has " + std::to_string(counts.size()) + " entries for " +
                             std::to_string(names.size()) + " FIELDS");
  if (width < 0) throw std::runtime_error(path + ": PCD header has no WIDTH");
  int64_t cells = 0;  // WIDTH * HEIGHT, which can overflow for header values
  if (__builtin_mul_overflow(width, height, &cells))
    throw std::runtime_error(path + ": PCD header WIDTH " + std::to_string(width) + " * HEIGHT " + std::to_string(height) +
                             " overflows a 64-bit point count");
  if (points < 0) points = cells;
  if (points != cells)
    throw std::runtime_error(path + ": PCD header POINTS " + std::to_string(points) + " != WIDTH * HEIGHT " +
                             std::to_string(cells));
  std::vector<RecordField> fields(names.size());
  size_t record = 0, values_per_row = 0;
  for (size_t i = 0; i < names.size(); ++i) {
    RecordField& f = fields[i];
    f.name = names[i];
    if (types[i].size() != 1) throw std::runtime_error(path + ": PCD TYPE '" + types[i] + "' is not one of F, I, U");
    f.type = pcd_field_type(types[i][0], static_cast<size_t>(pcd_count(sizes[i], path, "SIZE")), path, f.name);
    f.count = counts.empty() ? 1 : static_cast<size_t>(pcd_count(counts[i], path, "COUNT"));
    // A point of more than 2^20 values is no LiDAR record; bounding it keeps the sums below exact
    // and the row buffer of an ASCII file small.
    constexpr size_t kMaxValuesPerPoint = size_t{1} << 20;
    if (f.count > kMaxValuesPerPoint || values_per_row + f.count > kMaxValuesPerPoint)
      throw std::runtime_error(path + ": PCD field '" + f.name + "' has COUNT " + std::to_string(f.count) +
                               ": the FIELDS would hold more than " + std::to_string(kMaxValuesPerPoint) +
                               " values per point");
    f.offset = data_kind == "ascii" ? values_per_row : record;
    record += field_type_size(f.type) * f.count;
    values_per_row += f.count;
  }
  const ColumnPick pick = pick_columns(fields, path);
  if (data_kind == "binary_compressed")
    throw std::runtime_error(path + ": PCD DATA binary_compressed (LZF) is not supported; save the cloud as binary "
                             "or ascii (e.g. pcl_convert_pcd_ascii_binary " + path + " out.pcd 1)");
  if (data_kind == "binary") {
    const size_t have = bytes.size() - std::min(pos, bytes.size());
    check_binary_point_count(points, record, have, path, "PCD");
    return gather_binary_records(bytes.data() + pos, points, record, fields, pick, false, path);
  }
  if (data_kind != "ascii")
    throw std::runtime_error(path + ": PCD DATA '" + data_kind + "' is none of ascii, binary, binary_compressed");
  check_ascii_point_count(points, bytes.size() - std::min(pos, bytes.size()), path, "PCD");
  ColumnBuilder b(path, points, pick.intensity >= 0, pick.ring >= 0);
  const char* p = reinterpret_cast<const char*>(bytes.data()) + pos;
  const char* end = reinterpret_cast<const char*>(bytes.data()) + bytes.size();
  std::vector<double> row(values_per_row);
  for (int64_t i = 0; i < points; ++i) {
    for (size_t k = 0; k < values_per_row; ++k) {
      while (p < end && (*p == ' ' || *p == '\t' || *p == '\r' || (*p == '\n' && k == 0))) ++p;
      if (p >= end || *p == '\n')
        throw std::runtime_error(path + ": truncated PCD: header says " + std::to_string(points) + " points but " +
                                 (k == 0 ? "the data ends after " + std::to_string(i) + " rows"
                                         : "row " + std::to_string(i) + " has only " + std::to_string(k) + " values"));
      // strtod needs a terminated string: copy the token (short) out of the buffer.
      const char* q = p;
      while (q < end && *q != ' ' && *q != '\t' && *q != '\r' && *q != '\n') ++q;
      const std::string token(p, q);
      char* stop = nullptr;
      row[k] = std::strtod(token.c_str(), &stop);
      if (stop != token.c_str() + token.size())
        throw std::runtime_error(path + ": PCD row " + std::to_string(i) + " value " + std::to_string(k) + " '" + token +
                                 "' is not a number");
      p = q;
    }
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
    if (p < end && *p != '\n')
      throw std::runtime_error(path + ": PCD row " + std::to_string(i) + " has more than the " +
                               std::to_string(values_per_row) + " values FIELDS and COUNT describe");
    auto get = [&](int f) { return f < 0 ? 0.0 : row[fields[static_cast<size_t>(f)].offset]; };
    b.set(i, get(pick.x), get(pick.y), get(pick.z), get(pick.intensity), get(pick.ring));
  }
  return b.finish();
}

}  // namespace limoe::data

// read_ply_file(): the PLY header, then the vertex element in binary (either byte order) or ASCII.
#include "limoe/data/ply_reader.h"

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include "limoe/data/file_bytes.h"

namespace limoe::data {
namespace {

bool ply_type(const std::string& t, FieldType* out) {
  static const std::pair<const char*, FieldType> kTypes[] = {
      {"char", FieldType::kInt8},     {"int8", FieldType::kInt8},       {"uchar", FieldType::kUInt8},
      {"uint8", FieldType::kUInt8},   {"short", FieldType::kInt16},     {"int16", FieldType::kInt16},
      {"ushort", FieldType::kUInt16}, {"uint16", FieldType::kUInt16},   {"int", FieldType::kInt32},
      {"int32", FieldType::kInt32},   {"uint", FieldType::kUInt32},     {"uint32", FieldType::kUInt32},
      {"float", FieldType::kFloat32}, {"float32", FieldType::kFloat32}, {"double", FieldType::kFloat64},
      {"float64", FieldType::kFloat64}};
  for (const auto& [name, type] : kTypes)
    if (t == name) {
      *out = type;
      return true;
    }
  return false;
}

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<RecordField> properties;
  bool has_list = false;
  size_t record = 0;  // bytes per binary record (scalar properties only)
};

}  // namespace

PointColumns read_ply_file(const std::string& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, "PLY file");
  size_t pos = 0;
  auto next_line = [&](std::string* line) {
    if (pos >= bytes.size()) return false;
    size_t eol = pos;
    while (eol < bytes.size() && bytes[eol] != '\n') ++eol;
    line->assign(bytes.begin() + static_cast<std::ptrdiff_t>(pos), bytes.begin() + static_cast<std::ptrdiff_t>(eol));
    if (!line->empty() && line->back() == '\r') line->pop_back();
    pos = eol + 1;
    return true;
  };
  std::string line;
  if (!next_line(&line) || line != "ply") throw std::runtime_error(path + ": not a PLY file (no 'ply' first line)");
  std::string format;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (!ended && next_line(&line)) {
    std::istringstream in(line);
    std::string key;
    in >> key;
    if (key.empty() || key == "comment" || key == "obj_info") continue;
    if (key == "end_header") {
      ended = true;
    } else if (key == "format") {
      in >> format;
    } else if (key == "element") {
      PlyElement e;
      in >> e.name >> e.count;
      if (!in || e.count < 0) throw std::runtime_error(path + ": bad PLY header line '" + line + "'");
      elements.push_back(e);
    } else if (key == "property") {
      if (elements.empty()) throw std::runtime_error(path + ": PLY property before any element: '" + line + "'");
      PlyElement& e = elements.back();
      std::string type, name;
      in >> type;
      if (type == "list") {
        e.has_list = true;
        std::string count_type, item_type;
        in >> count_type >> item_type >> name;
        e.properties.push_back({name, FieldType::kUInt8, 0, 0});
        continue;
      }
      in >> name;
      RecordField f;
      f.name = name;
      if (!ply_type(type, &f.type)) throw std::runtime_error(path + ": PLY property '" + name + "' has unknown type '" + type + "'");
      f.offset = e.record;
      e.record += field_type_size(f.type);
      e.properties.push_back(f);
    } else {
      throw std::runtime_error(path + ": unexpected PLY header line '" + line + "'");
    }
  }
  if (!ended) throw std::runtime_error(path + ": PLY header has no end_header line");
  const bool ascii = format == "ascii";
  const bool big = format == "binary_big_endian";
  if (!ascii && !big && format != "binary_little_endian")
    throw std::runtime_error(path + ": PLY format '" + format + "' is none of ascii, binary_little_endian, binary_big_endian");
  size_t vertex = elements.size();
  for (size_t i = 0; i < elements.size(); ++i)
    if (elements[i].name == "vertex") {
      vertex = i;
      break;
    }
  if (vertex == elements.size()) throw std::runtime_error(path + ": PLY file has no vertex element");
  const PlyElement& v = elements[vertex];
  if (v.has_list) throw std::runtime_error(path + ": PLY vertex element has a list property; points need scalar properties");
  const ColumnPick pick = pick_columns(v.properties, path);
  // Skip the elements stored before the vertices.
  for (size_t i = 0; i < vertex; ++i) {
    if (elements[i].has_list)
      throw std::runtime_error(path + ": PLY element '" + elements[i].name + "' before the vertices has list properties; "
                               "store the vertex element first");
    if (ascii) {
      for (int64_t r = 0; r < elements[i].count; ++r)
        if (!next_line(&line)) throw std::runtime_error(path + ": truncated PLY in element '" + elements[i].name + "'");
    } else {
      check_binary_point_count(elements[i].count, elements[i].record, bytes.size() - std::min(pos, bytes.size()), path,
                               "PLY element '" + elements[i].name + "'", "records");
      pos += static_cast<size_t>(elements[i].count) * elements[i].record;
    }
  }
  const int64_t n = v.count;
  if (!ascii) {
    const size_t have = pos <= bytes.size() ? bytes.size() - pos : 0;
    check_binary_point_count(n, v.record, have, path, "PLY", "vertices");
    return gather_binary_records(bytes.data() + pos, n, v.record, v.properties, pick, big, path);
  }
  check_ascii_point_count(n, bytes.size() - std::min(pos, bytes.size()), path, "PLY", "vertices");
  ColumnBuilder b(path, n, pick.intensity >= 0, pick.ring >= 0);
  std::vector<double> row(v.properties.size());
  for (int64_t i = 0; i < n; ++i) {
    if (!next_line(&line))
      throw std::runtime_error(path + ": truncated PLY: header says " + std::to_string(n) + " vertices but the data ends after " +
                               std::to_string(i));
    std::istringstream in(line);
    for (size_t k = 0; k < row.size(); ++k) {
      std::string token;
      if (!(in >> token))
        throw std::runtime_error(path + ": PLY vertex " + std::to_string(i) + " has " + std::to_string(k) + " values, expected " +
                                 std::to_string(row.size()));
      char* stop = nullptr;
      row[k] = std::strtod(token.c_str(), &stop);
      if (stop != token.c_str() + token.size())
        throw std::runtime_error(path + ": PLY vertex " + std::to_string(i) + " value '" + token + "' is not a number");
    }
    auto get = [&](int f) { return f < 0 ? 0.0 : row[static_cast<size_t>(f)]; };
    b.set(i, get(pick.x), get(pick.y), get(pick.z), get(pick.intensity), get(pick.ring));
  }
  return b.finish();
}

}  // namespace limoe::data

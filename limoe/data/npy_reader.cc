// read_npy_file(): the .npy header dict (a Python literal) parsed by hand, then the array.
#include "limoe/data/npy_reader.h"

#include <cstring>
#include <stdexcept>
#include <vector>

#include "limoe/data/file_bytes.h"

namespace limoe::data {
namespace {

// The text after "'key':" in the header dict, up to the next ',' at depth 0 or the closing '}'.
std::string npy_header_value(const std::string& header, const std::string& key, const std::string& path) {
  const std::string quoted[2] = {"'" + key + "'", "\"" + key + "\""};
  size_t at = std::string::npos;
  for (const auto& q : quoted)
    if ((at = header.find(q)) != std::string::npos) {
      at += q.size();
      break;
    }
  if (at == std::string::npos) throw std::runtime_error(path + ": .npy header has no '" + key + "' entry: " + header);
  at = header.find(':', at);
  if (at == std::string::npos) throw std::runtime_error(path + ": .npy header entry '" + key + "' has no value");
  size_t end = at + 1;
  int depth = 0;
  for (; end < header.size(); ++end) {
    const char c = header[end];
    if (c == '(') ++depth;
    if (c == ')') --depth;
    if (depth == 0 && (c == ',' || c == '}')) break;
  }
  std::string v = header.substr(at + 1, end - at - 1);
  const size_t a = v.find_first_not_of(" \t"), b = v.find_last_not_of(" \t");
  return a == std::string::npos ? std::string() : v.substr(a, b - a + 1);
}

std::vector<int64_t> npy_shape(const std::string& text, const std::string& path) {
  if (text.size() < 2 || text.front() != '(' || text.back() != ')')
    throw std::runtime_error(path + ": .npy shape '" + text + "' is not a tuple");
  std::vector<int64_t> dims;
  std::string cur;
  for (size_t i = 1; i + 1 <= text.size(); ++i) {
    const char c = i + 1 == text.size() ? ',' : text[i];
    if (c == ',') {
      const size_t a = cur.find_first_not_of(' ');
      if (a != std::string::npos) {
        const std::string d = cur.substr(a, cur.find_last_not_of(' ') - a + 1);
        char* stop = nullptr;
        const long long v = std::strtoll(d.c_str(), &stop, 10);
        if (*stop != '\0' || v < 0) throw std::runtime_error(path + ": .npy shape '" + text + "' has a bad dimension");
        dims.push_back(v);
      }
      cur.clear();
    } else {
      cur += c;
    }
  }
  return dims;
}

}  // namespace

PointColumns read_npy_file(const std::string& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path, ".npy file");
  static const uint8_t kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  if (bytes.size() < 10 || std::memcmp(bytes.data(), kMagic, 6) != 0)
    throw std::runtime_error(path + ": not a .npy file (no \\x93NUMPY magic)");
  const int major = bytes[6];
  size_t header_len = 0, start = 0;
  if (major == 1) {
    header_len = static_cast<size_t>(bytes[8]) | (static_cast<size_t>(bytes[9]) << 8);
    start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw std::runtime_error(path + ": truncated .npy header");
    for (int k = 0; k < 4; ++k) header_len |= static_cast<size_t>(bytes[8 + k]) << (8 * k);
    start = 12;
  } else {
    throw std::runtime_error(path + ": .npy format version " + std::to_string(major) + " is not 1, 2 or 3");
  }
  if (start + header_len > bytes.size()) throw std::runtime_error(path + ": truncated .npy header");
  const std::string header(bytes.begin() + static_cast<std::ptrdiff_t>(start),
                           bytes.begin() + static_cast<std::ptrdiff_t>(start + header_len));
  std::string descr = npy_header_value(header, "descr", path);
  const std::string fortran = npy_header_value(header, "fortran_order", path);
  const std::vector<int64_t> shape = npy_shape(npy_header_value(header, "shape", path), path);
  if (descr.size() >= 2 && (descr.front() == '\'' || descr.front() == '"')) descr = descr.substr(1, descr.size() - 2);
  FieldType type = FieldType::kFloat32;
  if (descr == "<f4" || descr == "=f4" || descr == ">f4") type = FieldType::kFloat32;
  else if (descr == "<f8" || descr == "=f8" || descr == ">f8") type = FieldType::kFloat64;
  else throw std::runtime_error(path + ": .npy dtype '" + descr + "' is not float32 or float64 (convert with .astype(np.float32))");
  const bool big = descr.front() == '>';
  if (fortran != "True" && fortran != "False") throw std::runtime_error(path + ": .npy fortran_order '" + fortran + "' is not True/False");
  if (shape.size() != 2 || shape[1] < 3 || shape[1] > 5) {
    std::string s;
    for (int64_t d : shape) s += (s.empty() ? "" : ", ") + std::to_string(d);
    throw std::runtime_error(path + ": .npy shape [" + s + "] is not [N, 3|4|5] (x y z [intensity [ring]])");
  }
  const int64_t n = shape[0], c = shape[1];
  const size_t item = field_type_size(type);
  const size_t have = bytes.size() - start - header_len;
  check_binary_point_count(n, static_cast<size_t>(c) * item, have, path, ".npy", "rows");  // before n * c can overflow
  const size_t need = static_cast<size_t>(n * c) * item;
  if (have != need)
    throw std::runtime_error(path + ": " + (have < need ? "truncated" : "oversized") + " .npy: shape [" + std::to_string(n) +
                             ", " + std::to_string(c) + "] needs " + std::to_string(need) + " data bytes, the file holds " +
                             std::to_string(have));
  const uint8_t* data = bytes.data() + start + header_len;
  const bool column_major = fortran == "True";
  ColumnBuilder b(path, n, c >= 4, c >= 5);
  auto value = [&](int64_t i, int64_t j) {
    const int64_t k = column_major ? j * n + i : i * c + j;
    return decode_field(data + static_cast<size_t>(k) * item, type, big);
  };
  for (int64_t i = 0; i < n; ++i)
    b.set(i, value(i, 0), value(i, 1), value(i, 2), c >= 4 ? value(i, 3) : 0.0, c >= 5 ? value(i, 4) : 0.0);
  return b.finish();
}

}  // namespace limoe::data

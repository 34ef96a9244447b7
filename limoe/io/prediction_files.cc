// .label and PLY writers.
#include "limoe/io/prediction_files.h"

#include <ATen/ATen.h>

#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::io {
namespace {

bool names_class(const std::string& raw_name, const std::string& cls) {
  if (raw_name == cls) return true;
  const std::string tail = "." + cls;
  return raw_name.size() > tail.size() && raw_name.compare(raw_name.size() - tail.size(), tail.size(), tail) == 0;
}

// The value table[train_ids[i]] of every point, in point order: each id checked to lie in
// [0, table size), then check(value, id) (throws for a value the format cannot hold); errors name
// the file, the id and the point.
template <typename Check>
std::vector<int64_t> prediction_values(const std::string& path, const at::Tensor& train_ids,
                                       const std::vector<int64_t>& table, Check&& check) {
  TORCH_CHECK(train_ids.dim() == 1, path, ": train_ids must be [N], got ", train_ids.sizes());
  const at::Tensor ids = train_ids.to(at::kLong).contiguous();
  const int64_t n = ids.size(0), k = static_cast<int64_t>(table.size());
  const int64_t* p = ids.data_ptr<int64_t>();
  std::vector<int64_t> values(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    if (p[i] < 0 || p[i] >= k)
      throw std::out_of_range(path + ": train id " + std::to_string(p[i]) + " at point " + std::to_string(i) +
                              " outside [0, " + std::to_string(k) + ")");
    values[static_cast<size_t>(i)] = table[static_cast<size_t>(p[i])];
    check(values[static_cast<size_t>(i)], p[i]);
  }
  return values;
}

}  // namespace

std::vector<int64_t> inverse_label_map(const data::LabelMap& labels) {
  const int64_t C = labels.num_classes();
  constexpr int64_t kNone = std::numeric_limits<int64_t>::max();
  std::vector<int64_t> smallest(static_cast<size_t>(C + 1), kNone), named(static_cast<size_t>(C + 1), kNone);
  for (const auto& [raw, train] : labels.raw_to_train) {
    if (train < 0 || train > C) continue;
    auto& s = smallest[static_cast<size_t>(train)];
    if (raw < s) s = raw;
    if (train < C) {
      auto it = labels.raw_names.find(raw);
      if (it != labels.raw_names.end() && names_class(it->second, labels.class_names[static_cast<size_t>(train)]) &&
          raw < named[static_cast<size_t>(train)])
        named[static_cast<size_t>(train)] = raw;
    }
  }
  std::vector<int64_t> out(static_cast<size_t>(C + 1));
  for (int64_t c = 0; c <= C; ++c) {
    const size_t k = static_cast<size_t>(c);
    out[k] = named[k] != kNone ? named[k] : smallest[k];
    if (out[k] == kNone)
      throw std::runtime_error("label map '" + labels.name + "' (" + labels.path + "): " +
                               (c == C ? std::string("no raw id maps to ignore")
                                       : "class '" + labels.class_names[k] + "' has no raw id") +
                               "; cannot write raw labels");
    if (out[k] < 0 || out[k] > 0xFFFF)
      throw std::runtime_error("label map '" + labels.name + "': raw id " + std::to_string(out[k]) +
                               " does not fit the 16 semantic bits of a .label file");
  }
  return out;
}

void write_kitti_label_file(const std::string& path, const at::Tensor& train_ids, const std::vector<int64_t>& inverse) {
  const std::vector<int64_t> values = prediction_values(path, train_ids, inverse, [](int64_t, int64_t) {});
  std::vector<uint32_t> raw(values.size());
  for (size_t i = 0; i < values.size(); ++i) raw[i] = static_cast<uint32_t>(values[i]) & 0xFFFFu;
  write_file_atomically(path, [&](std::ostream& os) {
    os.write(reinterpret_cast<const char*>(raw.data()), static_cast<std::streamsize>(raw.size() * sizeof(uint32_t)));
  });
}

void write_nuscenes_lidarseg_file(const std::string& path, const at::Tensor& train_ids, const std::vector<int64_t>& table) {
  const std::vector<int64_t> values = prediction_values(path, train_ids, table, [&](int64_t v, int64_t id) {
    if (v < 1 || v > 255)
      throw std::out_of_range(path + ": class id " + std::to_string(v) + " for train id " + std::to_string(id) +
                              " is not a lidarseg prediction id (1..255)");
  });
  std::vector<uint8_t> bytes(values.size());
  for (size_t i = 0; i < values.size(); ++i) bytes[i] = static_cast<uint8_t>(values[i]);
  write_file_atomically(path, [&](std::ostream& os) {
    os.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  });
}

void write_ply(const std::string& path, const at::Tensor& points, const at::Tensor& colours) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, path, ": points must be [N, >= 3], got ", points.sizes());
  TORCH_CHECK(colours.dim() == 2 && colours.size(1) == 3 && colours.size(0) == points.size(0) &&
                  colours.scalar_type() == at::kByte,
              path, ": colours must be [N, 3] uint8 for ", points.size(0), " points, got ", colours.sizes());
  const at::Tensor xyz = points.slice(1, 0, 3).to(at::kFloat).contiguous();
  const at::Tensor rgb = colours.contiguous();
  const int64_t n = xyz.size(0);
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment written by LiMoE-cpp\nelement vertex " << n
         << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
            "property uchar blue\nend_header\n";
  // One 15-byte record per vertex; x86 is little-endian, as the format line says.
  std::vector<char> body(static_cast<size_t>(n) * 15);
  const float* f = xyz.data_ptr<float>();
  const uint8_t* c = rgb.data_ptr<uint8_t>();
  for (int64_t i = 0; i < n; ++i) {
    char* r = body.data() + 15 * i;
    std::memcpy(r, f + 3 * i, 12);
    std::memcpy(r + 12, c + 3 * i, 3);
  }
  write_file_atomically(path, [&](std::ostream& os) {
    const std::string h = header.str();
    os.write(h.data(), static_cast<std::streamsize>(h.size()));
    os.write(body.data(), static_cast<std::streamsize>(body.size()));
  });
}

}  // namespace limoe::io

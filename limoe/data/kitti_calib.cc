// KITTI calibration parsing and the LiDAR -> camera transform.
#include "limoe/data/kitti_calib.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "limoe/data/file_bytes.h"

namespace limoe::data {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

size_t expected_count(const std::string& key) {
  if (key == "P0" || key == "P1" || key == "P2" || key == "P3" || key == "Tr" ||
      key == "Tr_velo_to_cam" || key == "Tr_imu_to_velo" || key == "Tr_velo_cam" || key == "Tr_imu_velo")
    return 12;
  if (key == "R0_rect" || key == "R_rect") return 9;
  return 0;  // unknown key: kept as written
}

std::array<double, 16> to4x4(const std::vector<double>& v12) {
  return {v12[0], v12[1], v12[2], v12[3], v12[4], v12[5], v12[6], v12[7],
          v12[8], v12[9], v12[10], v12[11], 0, 0, 0, 1};
}

std::array<double, 16> mul(const std::array<double, 16>& a, const std::array<double, 16>& b) {
  std::array<double, 16> c{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) c[i * 4 + j] += a[i * 4 + k] * b[k * 4 + j];
  return c;
}

}  // namespace

int kitti_camera_index(const std::string& name) {
  if (name.size() == 7 && name.compare(0, 6, "image_") == 0 && name[6] >= '0' && name[6] <= '3')
    return name[6] - '0';
  throw std::runtime_error("KITTI camera '" + name + "' is not one of image_0 .. image_3");
}

const std::vector<double>& KittiCalib::at(const std::string& key) const {
  auto it = entries.find(key);
  if (it == entries.end())
    throw std::runtime_error((source.empty() ? std::string("<calib>") : source) +
                             ": calibration has no '" + key + "' entry");
  return it->second;
}

std::array<double, 12> KittiCalib::projection(int cam) const {
  if (cam < 0 || cam > 3) throw std::runtime_error(source + ": camera index must be 0..3");
  const auto& p = at("P" + std::to_string(cam));
  std::array<double, 12> out{};
  for (int i = 0; i < 12; ++i) out[i] = p[i];
  return out;
}

std::array<double, 9> KittiCalib::intrinsics(int cam) const {
  const auto p = projection(cam);
  return {p[0], p[1], p[2], p[4], p[5], p[6], p[8], p[9], p[10]};
}

std::array<double, 16> KittiCalib::velo_to_rect() const {
  if (has("Tr")) return to4x4(at("Tr"));
  const std::string tr_key = has("Tr_velo_to_cam") ? "Tr_velo_to_cam" : "Tr_velo_cam";
  const std::string r_key = has("R0_rect") ? "R0_rect" : "R_rect";
  if (!has(tr_key))
    throw std::runtime_error(source + ": calibration has neither 'Tr' (odometry) nor 'Tr_velo_to_cam' (object)");
  const auto tr = to4x4(at(tr_key));
  if (!has(r_key)) return tr;
  const auto& r = at(r_key);
  const std::array<double, 16> r4{r[0], r[1], r[2], 0, r[3], r[4], r[5], 0, r[6], r[7], r[8], 0, 0, 0, 0, 1};
  return mul(r4, tr);
}

std::array<double, 16> KittiCalib::lidar_to_cam(int cam) const {
  const auto p = projection(cam);
  const auto k = intrinsics(cam);
  // Solve K t = p4 (Cramer's rule; K is a 3x3 upper-triangular camera matrix in practice).
  const double det = k[0] * (k[4] * k[8] - k[5] * k[7]) - k[1] * (k[3] * k[8] - k[5] * k[6]) +
                     k[2] * (k[3] * k[7] - k[4] * k[6]);
  if (!(std::abs(det) > 1e-12))
    throw std::runtime_error(source + ": P" + std::to_string(cam) + " has a singular 3x3 block");
  const double b[3] = {p[3], p[7], p[11]};
  auto solve = [&](int col) {
    std::array<double, 9> m = k;
    for (int r = 0; r < 3; ++r) m[r * 3 + col] = b[r];
    return (m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
            m[2] * (m[3] * m[7] - m[4] * m[6])) / det;
  };
  const std::array<double, 16> shift{1, 0, 0, solve(0), 0, 1, 0, solve(1), 0, 0, 1, solve(2), 0, 0, 0, 1};
  return mul(shift, velo_to_rect());
}

KittiCalib parse_kitti_calib(const std::string& text, const std::string& source) {
  KittiCalib calib;
  calib.source = source;
  std::istringstream lines(text);
  std::string line;
  int line_no = 0;
  while (std::getline(lines, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty()) continue;
    const auto colon = t.find(':');
    const std::string where = source + ":" + std::to_string(line_no);
    if (colon == std::string::npos || colon == 0)
      throw std::runtime_error(where + ": expected 'KEY: values', got '" + t.substr(0, 40) + "'");
    const std::string key = trim(t.substr(0, colon));
    if (calib.entries.count(key)) throw std::runtime_error(where + ": key '" + key + "' appears twice");
    std::vector<double> values;
    std::istringstream fields(t.substr(colon + 1));
    std::string tok;
    while (fields >> tok) {
      errno = 0;
      char* end = nullptr;
      const double v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v))
        throw std::runtime_error(where + ": '" + key + "' has a bad number '" + tok + "'");
      values.push_back(v);
    }
    const size_t want = expected_count(key);
    if (want != 0 && values.size() != want)
      throw std::runtime_error(where + ": '" + key + "' has " + std::to_string(values.size()) +
                               " values, expected " + std::to_string(want));
    calib.entries.emplace(key, std::move(values));
  }
  if (calib.entries.empty()) throw std::runtime_error(source + ": calibration file has no entries");
  return calib;
}

KittiCalib read_kitti_calib(const std::string& path) {
  return parse_kitti_calib(read_file_text(path, "KITTI calibration"), path);
}

}  // namespace limoe::data

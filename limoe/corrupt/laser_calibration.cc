// A few lines of parsing for the Velodyne calibration YAML (flow mappings in a block list).
#include "limoe/corrupt/laser_calibration.h"

#include <cmath>
#include <cstdlib>
#include <map>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::corrupt {
namespace {

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

double to_number(const std::string& text, const std::string& origin, const std::string& key) {
  const std::string t = trim(text);
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(v))
    throw std::runtime_error(origin + ": value of '" + key + "' is not a number: '" + t + "'");
  return v;
}

}  // namespace

size_t LaserCalibration::nearest_by_elevation(double elevation) const {
  if (lasers.empty()) throw std::logic_error("LaserCalibration " + path + ": no lasers");
  size_t best = 0;
  for (size_t i = 1; i < lasers.size(); ++i)
    if (std::fabs(lasers[i].vert_correction - elevation) < std::fabs(lasers[best].vert_correction - elevation))
      best = i;
  return best;
}

LaserCalibration parse_laser_calibration(const std::string& text, const std::string& origin) {
  LaserCalibration cal;
  cal.path = origin;
  const size_t list = text.find("lasers:");
  if (list == std::string::npos) throw std::runtime_error(origin + ": no 'lasers:' list");
  // Every '{' ... '}' after "lasers:" is one laser.
  size_t pos = list;
  while (true) {
    const size_t open = text.find('{', pos);
    if (open == std::string::npos) break;
    const size_t close = text.find('}', open);
    if (close == std::string::npos) throw std::runtime_error(origin + ": unterminated '{' at byte " + std::to_string(open));
    std::map<std::string, std::string> kv;
    std::stringstream items(text.substr(open + 1, close - open - 1));
    std::string item;
    while (std::getline(items, item, ',')) {
      const size_t colon = item.find(':');
      if (colon == std::string::npos) {
        if (trim(item).empty()) continue;
        throw std::runtime_error(origin + ": laser entry " + std::to_string(cal.lasers.size()) +
                                 ": expected 'key: value', got '" + trim(item) + "'");
      }
      kv[trim(item.substr(0, colon))] = item.substr(colon + 1);
    }
    const std::string where = origin + " laser entry " + std::to_string(cal.lasers.size());
    const auto need = [&](const char* key) {
      auto it = kv.find(key);
      if (it == kv.end()) throw std::runtime_error(where + ": missing '" + key + "'");
      return to_number(it->second, where, key);
    };
    LaserInfo info;
    info.laser_id = static_cast<int64_t>(need("laser_id"));
    info.vert_correction = need("vert_correction");
    info.rot_correction = need("rot_correction");
    info.focal_distance = need("focal_distance");
    info.focal_slope = need("focal_slope");
    if (kv.count("min_intensity")) info.min_intensity = to_number(kv["min_intensity"], where, "min_intensity");
    cal.lasers.push_back(info);
    pos = close + 1;
  }
  if (cal.lasers.empty()) throw std::runtime_error(origin + ": 'lasers:' list is empty");
  const size_t num = text.find("num_lasers:");
  if (num != std::string::npos) {
    const size_t eol = text.find('\n', num);
    const double count = to_number(text.substr(num + 11, eol == std::string::npos ? std::string::npos : eol - num - 11),
                                   origin, "num_lasers");
    if (static_cast<size_t>(count) != cal.lasers.size())
      throw std::runtime_error(origin + ": num_lasers is " + std::to_string(static_cast<int64_t>(count)) + " but " +
                               std::to_string(cal.lasers.size()) + " lasers are listed");
  }
  return cal;
}

LaserCalibration read_laser_calibration(const std::string& path) {
  return parse_laser_calibration(io::read_file(path, "laser calibration file"), path);
}

}  // namespace limoe::corrupt

// One line per corruption; the order is Robo3D's table order.
#include "limoe/corrupt/corruption_registry.h"

#include <sstream>
#include <stdexcept>

#include "limoe/corrupt/beam_missing.h"
#include "limoe/corrupt/cross_sensor.h"
#include "limoe/corrupt/crosstalk.h"
#include "limoe/corrupt/fog.h"
#include "limoe/corrupt/incomplete_echo.h"
#include "limoe/corrupt/motion_blur.h"
#include "limoe/corrupt/snow.h"
#include "limoe/corrupt/wet_ground.h"

namespace limoe::corrupt {

const std::vector<CorruptionInfo>& corruptions() {
  static const std::vector<CorruptionInfo> kAll = {
      {"fog", "weather", "backscattering beta", &fog, false},
      {"wet_ground", "weather", "water height; noise floor", &wet_ground, true},
      {"snow", "weather", "snowfall rate; terminal velocity", &snow, true},
      {"motion_blur", "external", "translation sigma", &motion_blur, false},
      {"beam_missing", "external", "beams drawn for deletion", &beam_missing, false},
      {"crosstalk", "sensor", "fraction of points", &crosstalk, false},
      {"incomplete_echo", "sensor", "vehicle drop ratio", &incomplete_echo, true},
      {"cross_sensor", "sensor", "beams removed, then every 2nd point", &cross_sensor, false},
  };
  return kAll;
}

std::vector<std::string> corruption_names() {
  std::vector<std::string> names;
  for (const auto& c : corruptions()) names.push_back(c.name);
  return names;
}

const CorruptionInfo& find_corruption(const std::string& name) {
  for (const auto& c : corruptions())
    if (c.name == name) return c;
  std::string valid;
  for (const auto& c : corruptions()) valid += (valid.empty() ? "" : ", ") + c.name;
  throw std::invalid_argument("unknown corruption '" + name + "' (valid: " + valid + ")");
}

TrackedScan apply_corruption_tracked(const std::string& name, const data::Scan& scan, Severity severity,
                                     uint64_t seed, const CorruptionContext& context) {
  return find_corruption(name).apply(scan, severity, seed, context);
}

data::Scan apply_corruption(const std::string& name, const data::Scan& scan, Severity severity, uint64_t seed,
                            const CorruptionContext& context) {
  return apply_corruption_tracked(name, scan, severity, seed, context).scan;
}

std::string describe_setting(const std::string& name, Severity severity, Benchmark benchmark) {
  std::ostringstream s;
  if (name == "fog") {
    s << "beta=" << fog_params(benchmark, severity).beta;
  } else if (name == "wet_ground") {
    const auto p = wet_ground_params(benchmark, severity);
    s << "water_height=" << p.water_height * 1000 << "mm noise_floor=" << p.noise_floor;
  } else if (name == "snow") {
    const auto p = snow_params(benchmark, severity);
    s << "snowfall_rate=" << p.snowfall_rate << "mm/h terminal_velocity=" << p.terminal_velocity << "m/s";
  } else if (name == "motion_blur") {
    s << "trans_std=" << motion_blur_params(benchmark, severity).trans_std << "m";
  } else if (name == "beam_missing") {
    const auto p = beam_missing_params(benchmark, severity);
    s << "draws=" << p.num_draws << " from " << p.first_beam << ".." << p.last_beam;
  } else if (name == "crosstalk") {
    s << "fraction=" << crosstalk_params(benchmark, severity).fraction;
  } else if (name == "incomplete_echo") {
    s << "drop_ratio=" << incomplete_echo_params(benchmark, severity).drop_ratio;
  } else if (name == "cross_sensor") {
    s << "beams_removed=" << cross_sensor_beams(benchmark, severity).size() << " then every 2nd point";
  } else {
    find_corruption(name);  // throws with the valid names
  }
  return s.str();
}

}  // namespace limoe::corrupt

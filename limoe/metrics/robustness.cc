// CE / RR / mCE / mRR and the baseline JSON reader.
#include "limoe/metrics/robustness.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"
#include "limoe/io/json_text.h"
#include "limoe/io/resources.h"

namespace limoe::metrics {
namespace {

const std::vector<std::string>& robo3d_order() {
  static const std::vector<std::string> kOrder = {"fog",          "wet_ground", "snow",            "motion_blur",
                                                  "beam_missing", "crosstalk",  "incomplete_echo", "cross_sensor"};
  return kOrder;
}

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }

double number(const nlohmann::json& j, const std::string& origin, const std::string& where) {
  if (!j.is_number()) throw std::runtime_error(origin + ": " + where + " must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw std::runtime_error(origin + ": " + where + " is not finite");
  return v;
}

}  // namespace

double RobustnessBaseline::average_of(const std::string& corruption) const {
  auto a = average.find(corruption);
  if (a != average.end()) return a->second;
  auto p = per_severity.find(corruption);
  if (p != per_severity.end() && !p->second.empty()) return mean(p->second);
  throw std::runtime_error("robustness baseline " + (path.empty() ? name : path) + " has no result for corruption '" +
                           corruption + "'");
}

RobustnessBaseline parse_robustness_baseline(const std::string& json_text, const std::string& origin) {
  const nlohmann::json j = io::parse_json(json_text, origin);
  if (!j.is_object()) throw std::runtime_error(origin + ": top level must be an object");
  static const std::set<std::string> kTop = {"name", "benchmark", "unit", "clean", "corruptions", "source",
                                             "model", "mce", "mrr", "note"};
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!kTop.count(it.key())) throw std::runtime_error(origin + ": unknown key '" + it.key() + "'");
  RobustnessBaseline b;
  b.path = origin;
  b.name = j.value("name", std::string());
  b.benchmark = j.value("benchmark", std::string());
  const std::string unit = j.value("unit", std::string("percent"));
  double scale = 1.0;
  if (unit == "fraction")
    scale = 100.0;
  else if (unit != "percent")
    throw std::runtime_error(origin + ": 'unit' must be \"percent\" or \"fraction\", got \"" + unit + "\"");
  if (!j.contains("clean")) throw std::runtime_error(origin + ": missing 'clean' (clean mIoU)");
  b.clean = number(j["clean"], origin, "clean") * scale;
  if (!j.contains("corruptions") || !j["corruptions"].is_object() || j["corruptions"].empty())
    throw std::runtime_error(origin + ": 'corruptions' must be a non-empty object");
  for (auto it = j["corruptions"].begin(); it != j["corruptions"].end(); ++it) {
    const std::string where = "corruptions." + it.key();
    if (!it.value().is_object()) throw std::runtime_error(origin + ": " + where + " must be an object");
    std::vector<double> levels;
    for (auto f = it.value().begin(); f != it.value().end(); ++f)
      if (f.key() != "light" && f.key() != "moderate" && f.key() != "heavy" && f.key() != "average")
        throw std::runtime_error(origin + ": unknown key '" + where + "." + f.key() + "'");
    const int given = static_cast<int>(it.value().contains("light")) + it.value().contains("moderate") +
                      it.value().contains("heavy");
    if (given == 3) {
      for (const char* level : {"light", "moderate", "heavy"})
        levels.push_back(number(it.value()[level], origin, where + "." + level) * scale);
      b.per_severity[it.key()] = levels;
    } else if (given != 0) {
      throw std::runtime_error(origin + ": " + where + " gives only some severities (need light, moderate, heavy)");
    }
    if (it.value().contains("average")) {
      b.average[it.key()] = number(it.value()["average"], origin, where + ".average") * scale;
    } else if (given != 3) {
      throw std::runtime_error(origin + ": " + where + " needs 'average' or all three severities");
    }
  }
  return b;
}

RobustnessBaseline load_robustness_baseline(const std::string& path) {
  return parse_robustness_baseline(io::read_file(path, "robustness baseline file"), path);
}

std::string find_robustness_baseline(const std::string& name_or_path) {
  if (name_or_path.empty()) throw std::invalid_argument("robustness baseline: empty name");
  const bool is_path = name_or_path.find('/') != std::string::npos ||
                       (name_or_path.size() > 5 && name_or_path.substr(name_or_path.size() - 5) == ".json");
  if (is_path) return name_or_path;
  return io::find_resource_file(io::resource_dirs("robustness", "LIMOE_ROBUSTNESS_DIR"),
                                {name_or_path + ".json", "baseline_" + name_or_path + ".json"},
                                "robustness baseline '" + name_or_path + "'");
}

std::string default_robustness_baseline(const std::string& benchmark) {
  if (benchmark != "semantickitti-c" && benchmark != "nuscenes-c" && benchmark != "wod-c")
    throw std::invalid_argument("no shipped robustness baseline for benchmark '" + benchmark +
                                "' (semantickitti-c, nuscenes-c, wod-c)");
  return "minkunet18-cr1.0_" + benchmark;
}

RobustnessReport compute_robustness(const std::map<std::string, std::vector<double>>& miou, double clean_miou,
                                    const RobustnessBaseline& baseline, const std::vector<std::string>& order) {
  if (!(clean_miou > 0.0)) throw std::invalid_argument("compute_robustness: clean mIoU must be > 0 (percent)");
  if (miou.empty()) throw std::invalid_argument("compute_robustness: no corruption results given");
  std::vector<std::string> names = order;
  if (names.empty()) {
    for (const auto& n : robo3d_order())
      if (miou.count(n)) names.push_back(n);
    for (const auto& [n, v] : miou)
      if (std::find(names.begin(), names.end(), n) == names.end()) names.push_back(n);
  }
  RobustnessReport r;
  r.baseline = baseline.name;
  r.clean = clean_miou;
  for (const auto& name : names) {
    auto it = miou.find(name);
    if (it == miou.end()) throw std::invalid_argument("compute_robustness: no mIoU given for '" + name + "'");
    const std::vector<double>& m = it->second;
    if (m.empty() || m.size() > 3)
      throw std::invalid_argument("compute_robustness: '" + name + "' needs 1 (average) or up to 3 severity mIoUs");
    for (double v : m)
      if (!(v >= 0.0 && v <= 100.0))
        throw std::invalid_argument("compute_robustness: mIoU of '" + name + "' must be in [0, 100] percent");
    CorruptionRobustness c;
    c.corruption = name;
    c.miou = m;
    c.average = mean(m);
    auto per = baseline.per_severity.find(name);
    double model_err = 0.0, base_err = 0.0;
    if (m.size() == 3 && per != baseline.per_severity.end()) {
      for (size_t l = 0; l < 3; ++l) {
        model_err += 100.0 - m[l];
        base_err += 100.0 - per->second[l];
      }
    } else if (m.size() == 1 || m.size() == 3) {
      model_err = 100.0 - c.average;
      base_err = 100.0 - baseline.average_of(name);
    } else {
      throw std::invalid_argument("compute_robustness: '" + name +
                                  "' has 2 severity values; give all 3 or the average");
    }
    if (!(base_err > 0.0))
      throw std::invalid_argument("compute_robustness: baseline mIoU of '" + name + "' is 100%, CE undefined");
    c.ce = 100.0 * model_err / base_err;
    c.rr = 100.0 * c.average / clean_miou;
    r.corruptions.push_back(c);
  }
  for (const auto& c : r.corruptions) {
    r.mce += c.ce;
    r.mrr += c.rr;
  }
  r.mce /= r.corruptions.size();
  r.mrr /= r.corruptions.size();
  r.complete = true;
  for (const auto& n : robo3d_order())
    if (!miou.count(n)) r.complete = false;
  return r;
}

std::string robustness_to_json(const RobustnessReport& report) {
  nlohmann::json cs = nlohmann::json::object();
  for (const auto& c : report.corruptions)
    cs[c.corruption] = {{"mIoU", c.miou}, {"average", c.average}, {"CE", c.ce}, {"RR", c.rr}};
  const nlohmann::json j = {{"baseline", report.baseline}, {"clean", report.clean},       {"mCE", report.mce},
                            {"mRR", report.mrr},           {"complete", report.complete}, {"unit", "percent"},
                            {"corruptions", cs}};
  return j.dump(2) + "\n";
}

std::string format_robustness_table(const RobustnessReport& report) {
  std::ostringstream s;
  char line[256];
  std::snprintf(line, sizeof line, "%-16s %8s %8s %8s %8s %8s %8s\n", "corruption", "light", "moderate", "heavy",
                "mIoU", "CE", "RR");
  s << line;
  for (const auto& c : report.corruptions) {
    std::string cells[3] = {"-", "-", "-"};
    if (c.miou.size() == 3)
      for (int l = 0; l < 3; ++l) {
        char v[32];
        std::snprintf(v, sizeof v, "%.2f", c.miou[static_cast<size_t>(l)]);
        cells[l] = v;
      }
    std::snprintf(line, sizeof line, "%-16s %8s %8s %8s %8.2f %8.2f %8.2f\n", c.corruption.c_str(), cells[0].c_str(),
                  cells[1].c_str(), cells[2].c_str(), c.average, c.ce, c.rr);
    s << line;
  }
  std::snprintf(line, sizeof line, "clean %.2f  mCE %.2f  mRR %.2f  (baseline: %s%s)\n", report.clean, report.mce,
                report.mrr, report.baseline.c_str(), report.complete ? "" : "; not all 8 corruptions given");
  s << line;
  return s.str();
}

}  // namespace limoe::metrics

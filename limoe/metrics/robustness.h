// Robo3D robustness metrics: corruption error CE_i and resilience rate RR_i per corruption, and
// their means mCE and mRR, from per-corruption per-severity mIoUs and a baseline results file.
// Not for: computing mIoU itself (confusion.h) or producing the corrupted data (limoe/corrupt/).
#pragma once

#include <map>
#include <string>
#include <vector>

namespace limoe::metrics {

// Published results of the reference model (MinkUNet-18 cr1.0 in Robo3D), all in percent.
struct RobustnessBaseline {
  std::string name;
  std::string benchmark;  // e.g. "semantickitti-c"
  std::string path;       // file it came from ("" when built in code)
  double clean = 0.0;     // clean mIoU
  std::map<std::string, std::vector<double>> per_severity;  // corruption -> {light, moderate, heavy}
  std::map<std::string, double> average;                    // corruption -> mean over severities

  // The baseline's mean mIoU of `corruption` (stated average, else the mean of per_severity);
  // throws naming the file when the baseline has no number for it.
  double average_of(const std::string& corruption) const;
};

// JSON: {"name", "benchmark", "unit": "percent" | "fraction", "clean",
//        "corruptions": {"fog": {"light", "moderate", "heavy", "average"} ...}}; every corruption
// needs "average" or all three severities. Unknown keys are errors naming the JSON path.
RobustnessBaseline load_robustness_baseline(const std::string& path);

// A baseline file by path (anything with '/' or ending in ".json") or by name: "<name>.json" or
// "baseline_<name>.json" in $LIMOE_ROBUSTNESS_DIR, <source>/configs/robustness and
// <exe>/../share/limoe/configs/robustness. Throws listing the places tried.
std::string find_robustness_baseline(const std::string& name_or_path);
// The shipped MinkUNet-18 baseline of a benchmark ("semantickitti-c", "nuscenes-c", "wod-c"),
// e.g. "minkunet18-cr1.0_semantickitti-c" (a name for find_robustness_baseline).
std::string default_robustness_baseline(const std::string& benchmark);
RobustnessBaseline parse_robustness_baseline(const std::string& json_text, const std::string& origin);

struct CorruptionRobustness {
  std::string corruption;
  std::vector<double> miou;  // the model's mIoU per given severity (1 value = an average), percent
  double average = 0.0;      // mean of miou
  double ce = 0.0;           // Σ_l (100 − m_l) / Σ_l (100 − b_l), percent
  double rr = 0.0;           // Σ_l m_l / (L · clean), percent
};

struct RobustnessReport {
  std::string baseline;
  double clean = 0.0;
  std::vector<CorruptionRobustness> corruptions;  // in the order given
  double mce = 0.0;     // mean CE over `corruptions`
  double mrr = 0.0;     // mean RR over `corruptions`
  bool complete = false;  // all 8 Robo3D corruptions were given
};

// `miou`: corruption -> the model's mIoU in percent, either {light, moderate, heavy} or a single
// average. With three values and a baseline that has per-severity numbers, CE uses the sums over
// the levels (docs/formats.md §3.3); otherwise the averages, which is the same quantity. `order` fixes
// the report order (default: Robo3D order, then any others alphabetically).
RobustnessReport compute_robustness(const std::map<std::string, std::vector<double>>& miou, double clean_miou,
                                    const RobustnessBaseline& baseline, const std::vector<std::string>& order = {});

// {"baseline", "clean", "mCE", "mRR", "complete", "corruptions": {name: {"mIoU", "CE", "RR", ...}}}.
std::string robustness_to_json(const RobustnessReport& report);
// Terminal table: one row per corruption (mIoU per severity, average, CE, RR), then mCE / mRR.
std::string format_robustness_table(const RobustnessReport& report);

}  // namespace limoe::metrics

// `limoe_train analyze`: expert loadings of a finished CML or SMS run measured in eval mode (clean
// gates) over a dataset: CML gates by beam and by distance to the ego, SMS gates by class (plus the
// fused and per-net mIoU). Not for: the bins or the charts (expert_loading.h) or training.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::stages::analysis {

// "cml" when the config has a "cml" section or model.student, "sms" when it has an "sms" section
// or model.nets; throws naming `source` otherwise.
std::string detect_stage(const nlohmann::json& config, const std::string& source);

struct AnalyzeOptions {
  nlohmann::json config;      // the run's resolved config (its config.json, --set applied)
  std::string source;         // where the config came from (messages)
  std::string checkpoint;     // the weights (a checkpoint of that run)
  std::string out_dir;        // CSV / PNG / JSON go here
  int64_t max_scans = 0;      // 0 = every scan of the dataset
  // CML: "train" (default) or "val"... CML configs have only data.train; SMS: "val" (default,
  // falls back to "train" when the config has none) or "train".
  std::string split;
};

struct AnalyzeResult {
  std::string stage;               // "cml" | "sms"
  std::vector<std::string> files;  // written
  nlohmann::json summary;          // scans, points, SMS mIoU
};

AnalyzeResult analyze_run(const AnalyzeOptions& options);

}  // namespace limoe::stages::analysis

// The JSONL metrics log of a run: one JSON object per line (step, epoch, lr, losses, time,
// throughput...), flushed per line so a crash loses at most the line being written.
// Not for: console progress (limoe/io/progress.h) or evaluation reports.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace limoe::stages {

class MetricsLog {
 public:
  // Opens `path` for appending. resume_step >= 0: first drops the lines whose "step" is greater
  // (written after the checkpoint the run resumes from), so the log reads as one clean run;
  // < 0: starts a new log, replacing an old one.
  MetricsLog(std::string path, int64_t resume_step = -1);

  void write(const nlohmann::json& record);
  // Keys in insertion order (step first), which reads better in a log.
  void write(const nlohmann::ordered_json& record);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::ofstream out_;
};

// Every record of a JSONL file (throws naming the file and line for a line that is not JSON).
std::vector<nlohmann::json> read_jsonl(const std::string& path);

}  // namespace limoe::stages

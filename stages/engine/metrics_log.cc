// MetricsLog: append-only JSONL with a trim on resume.
#include "stages/engine/metrics_log.h"

#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::stages {

MetricsLog::MetricsLog(std::string path, int64_t resume_step) : path_(std::move(path)) {
  namespace fs = std::filesystem;
  if (fs::path(path_).has_parent_path()) fs::create_directories(fs::path(path_).parent_path());
  if (resume_step >= 0 && fs::exists(path_)) {
    std::istringstream in(io::read_file(path_));
    std::string kept, line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
      // A torn last line (crash mid-write) or a later step is dropped.
      if (j.is_discarded() || !j.is_object()) continue;
      if (j.contains("step") && j["step"].is_number_integer() && j["step"].get<int64_t>() > resume_step) continue;
      kept += line + "\n";
    }
    io::write_text_atomically(path_, kept);
    out_.open(path_, std::ios::app);
  } else {
    out_.open(path_, std::ios::trunc);
  }
  if (!out_) throw std::runtime_error(path_ + ": cannot open the metrics log for writing");
}

void MetricsLog::write(const nlohmann::json& record) { write(nlohmann::ordered_json(record)); }

void MetricsLog::write(const nlohmann::ordered_json& record) {
  out_ << record.dump() << "\n";
  out_.flush();
  if (!out_) throw std::runtime_error(path_ + ": write to the metrics log failed");
}

std::vector<nlohmann::json> read_jsonl(const std::string& path) {
  std::istringstream in(io::read_file(path));
  std::vector<nlohmann::json> out;
  std::string line;
  int64_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    try {
      out.push_back(nlohmann::json::parse(line));
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(path + ":" + std::to_string(n) + ": not JSON: " + e.what());
    }
  }
  return out;
}

}  // namespace limoe::stages

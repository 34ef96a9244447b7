// read_run_curves / write_run_plots: the run folder's JSONL logs into three charts.
#include "stages/engine/run_plots.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "limoe/data/image_io.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/json_text.h"

namespace limoe::stages {
namespace {

namespace fs = std::filesystem;

// Calls on_record(record, where) for each non-empty line; `where` is "<file>:<line>".
template <typename F>
void for_each_jsonl_object(const std::string& path, F&& on_record) {
  std::istringstream in(io::read_file(path));
  std::string line;
  for (int64_t n = 1; std::getline(in, line); ++n) {
    if (line.empty() || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(n);
    const nlohmann::json j = io::parse_json(line, where);
    if (!j.is_object()) throw std::runtime_error(where + ": expected a JSON object per line");
    on_record(j, where);
  }
}

double record_step(const nlohmann::json& j, const std::string& where) {
  auto it = j.find("step");
  if (it == j.end() || !it->is_number()) throw std::runtime_error(where + ": no numeric \"step\"");
  return it->get<double>();
}

}  // namespace

RunCurves read_run_curves(const std::string& run_dir) {
  const std::string metrics = (fs::path(run_dir) / "metrics.jsonl").string();
  if (!fs::is_regular_file(metrics))
    throw std::runtime_error(run_dir + ": no metrics.jsonl (is this a training work folder?)");
  RunCurves c;
  c.lr.name = "lr";
  c.val_miou.name = "val mIoU";
  size_t records = 0;
  for_each_jsonl_object(metrics, [&](const nlohmann::json& j, const std::string& where) {
    const double step = record_step(j, where);
    ++records;
    if (j.contains("lr")) {
      if (!j["lr"].is_number()) throw std::runtime_error(where + ": \"lr\" is not a number");
      c.lr.x.push_back(step);
      c.lr.y.push_back(j["lr"].get<double>());
    }
    if (!j.contains("losses")) return;
    const auto& losses = j["losses"];
    if (!losses.is_object()) throw std::runtime_error(where + ": \"losses\" is not an object");
    for (const auto& [key, value] : losses.items()) {
      if (!value.is_number()) throw std::runtime_error(where + ": losses." + key + " is not a number");
      viz::PlotSeries* s = nullptr;
      for (auto& e : c.losses)
        if (e.name == key) s = &e;
      if (!s) {
        c.losses.push_back({key, {}, {}});
        s = &c.losses.back();
      }
      s->x.push_back(step);
      s->y.push_back(value.get<double>());
    }
  });
  if (records == 0) throw std::runtime_error(metrics + ": holds no record");
  const std::string eval = (fs::path(run_dir) / "eval.jsonl").string();
  if (fs::is_regular_file(eval))
    for_each_jsonl_object(eval, [&](const nlohmann::json& j, const std::string& where) {
      const double step = record_step(j, where);
      auto it = j.find("miou");
      if (it == j.end() || !it->is_number()) throw std::runtime_error(where + ": no numeric \"miou\"");
      c.val_miou.x.push_back(step);
      c.val_miou.y.push_back(it->get<double>());
    });
  return c;
}

std::vector<std::string> write_run_plots(const RunCurves& curves, const std::string& out_dir) {
  fs::create_directories(out_dir);
  std::vector<std::string> written;
  auto save = [&](const std::vector<viz::PlotSeries>& series, const viz::LinePlotOptions& o, const std::string& file) {
    const std::string path = (fs::path(out_dir) / file).string();
    data::write_image_png(path, viz::render_line_plot(series, o));
    written.push_back(path);
  };
  viz::LinePlotOptions o;
  if (!curves.losses.empty()) {
    o.title = "training loss";
    o.y_label = "loss";
    save(curves.losses, o, "loss.png");
  }
  if (!curves.lr.x.empty()) {
    o.title = "learning rate";
    o.y_label = "lr";
    o.log_y = true;
    for (double v : curves.lr.y) o.log_y = o.log_y && v > 0;
    save({curves.lr}, o, "lr.png");
    o.log_y = false;
  }
  if (!curves.val_miou.x.empty()) {
    o.title = "validation mIoU";
    o.y_label = "mIoU (%)";
    save({curves.val_miou}, o, "val_miou.png");
  }
  return written;
}

}  // namespace limoe::stages

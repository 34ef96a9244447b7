// analyze_run: rebuild the run's task and model from its config, load the checkpoint, measure.
#include "stages/analysis/analyze.h"

#include <filesystem>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "stages/engine/checkpoint.h"
#include "stages/cml/cml_task.h"
#include "stages/sms/sms_task.h"
#include "stages/engine/trainer.h"

namespace limoe::stages::analysis {
namespace fs = std::filesystem;

std::string detect_stage(const nlohmann::json& c, const std::string& source) {
  const bool model = c.contains("model") && c["model"].is_object();
  if (c.contains("cml") || (model && c["model"].contains("student"))) return "cml";
  if (c.contains("sms") || (model && c["model"].contains("nets"))) return "sms";
  throw std::runtime_error(source + ": neither a CML config (model.student) nor an SMS config (model.nets)");
}

AnalyzeResult analyze_run(const AnalyzeOptions& o) {
  AnalyzeResult r;
  r.stage = detect_stage(o.config, o.source);
  config::ConfigObject root(o.config, "", o.source);
  EngineConfig::read(root);  // the engine's keys are part of the run's config; not used here
  fs::create_directories(o.out_dir);
  const Checkpoint ckpt = load_checkpoint(o.checkpoint);
  if (r.stage == "cml") {
    CmlConfig cfg = CmlConfig::read(root);
    root.finish();
    if (!o.split.empty() && o.split != "train")
      throw std::runtime_error(o.source + ": a CML config has only data.train (got split \"" + o.split + "\")");
    CmlTask task(cfg);
    CmlModelImpl model(cfg, /*load_weights=*/false);
    load_module_state(model, ckpt.model, o.checkpoint);
    ExpertLoading beam = task.make_beam_loading(), dist = task.make_distance_loading();
    task.measure_loadings(model, task.data(), o.max_scans, beam, dist);
    write_loading(beam, o.out_dir, "cml_beam_eval", "CML expert loadings by beam (eval gates)");
    write_loading(dist, o.out_dir, "cml_distance_eval", "CML expert loadings by distance to the ego, m (eval gates)");
    for (const char* s : {"cml_beam_eval", "cml_distance_eval"})
      for (const char* ext : {".csv", ".png"}) r.files.push_back((fs::path(o.out_dir) / (std::string(s) + ext)).string());
    r.summary = {{"stage", "cml"}, {"points", beam.total_points()}, {"experts", cfg.expert_names()}};
  } else {
    SmsConfig cfg = SmsConfig::read(root);
    root.finish();
    SmsTask task(cfg);
    SmsModelImpl model(cfg, task.num_classes(), /*load_weights=*/false);
    load_module_state(model, ckpt.model, o.checkpoint);
    const bool use_val = (o.split.empty() || o.split == "val") && task.val_data();
    if (o.split == "val" && !task.val_data()) throw std::runtime_error(o.source + ": split \"val\" but the config has no data.val");
    if (!o.split.empty() && o.split != "val" && o.split != "train")
      throw std::runtime_error("analyze: split must be train or val, got \"" + o.split + "\"");
    const DataSource& source = use_val ? *task.val_data() : task.train_data();
    ExpertLoading by_class = task.make_class_loading();
    const SmsEval e = task.evaluate(model, source, &by_class, o.max_scans);
    write_loading(by_class, o.out_dir, "sms_class_eval", "SMS expert loadings by class (eval gates)");
    r.summary = e.to_json(task.class_names(), cfg.net_names());
    r.summary["stage"] = "sms";
    r.summary["split"] = use_val ? "val" : "train";
    const std::string j = (fs::path(o.out_dir) / "sms_eval.json").string();
    io::write_text_atomically(j, r.summary.dump(2) + "\n");
    r.files = {(fs::path(o.out_dir) / "sms_class_eval.csv").string(), (fs::path(o.out_dir) / "sms_class_eval.png").string(), j};
  }
  return r;
}

}  // namespace limoe::stages::analysis

// `limoe_train analyze`: expert loadings of a finished CML / SMS run.
#include <filesystem>
#include <iostream>
#include <memory>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "stages/analysis/analyze.h"
#include "tools/commands.h"
#include "tools/output_checks.h"

namespace limoe::tools {
namespace fs = std::filesystem;

namespace {

struct AnalyzeArgs {
  std::string run_dir;
  std::string config;
  std::vector<std::string> overrides;
  std::string checkpoint;
  std::string out;
  std::string split;
  int64_t max_scans = 0;
  bool force = false;
};

// The output folder: the same rules as every command's (docs/reliability.md section 1): not an
// input (the checkpoint, the config, a data root), and a non-empty folder only when it is an
// earlier analyze output (it holds one of the files analyze writes) or with --force.
void check_analyze_out(const std::string& out, const stages::analysis::AnalyzeOptions& o, const std::string& config_path,
                       bool force) {
  std::vector<io::InputPath> inputs = config_data_roots(o.config);
  inputs.push_back({"--checkpoint", o.checkpoint, true});
  inputs.push_back({"--config", config_path, true});
  io::refuse_output_over_inputs("--out", out, inputs, false);
  const bool earlier = fs::exists(fs::path(out) / "cml_beam_eval.csv") || fs::exists(fs::path(out) / "sms_eval.json");
  if (!earlier) io::refuse_foreign_output_folder("--out", out, "cml_beam_eval.csv", "limoe_train analyze", force);
}

void run_analyze(const AnalyzeArgs& a) {
  stages::analysis::AnalyzeOptions o;
  std::string config_path = a.config;
  if (config_path.empty()) {
    if (a.run_dir.empty()) throw std::runtime_error("analyze: give --run <work dir> or --config and --checkpoint");
    config_path = (fs::path(a.run_dir) / "config.json").string();
    if (!fs::exists(config_path)) throw std::runtime_error(config_path + ": not found (is " + a.run_dir + " a cml/sms work dir?)");
  }
  o.config = config::resolve_config(config_path, a.overrides);
  o.source = config_path;
  o.checkpoint = a.checkpoint;
  if (o.checkpoint.empty()) {
    if (a.run_dir.empty()) throw std::runtime_error("analyze: --checkpoint is required without --run");
    o.checkpoint = (fs::path(a.run_dir) / "checkpoints" / "last.ckpt").string();
  }
  if (!fs::exists(o.checkpoint)) throw std::runtime_error(o.checkpoint + ": checkpoint not found");
  o.out_dir = !a.out.empty() ? a.out : !a.run_dir.empty() ? (fs::path(a.run_dir) / "loadings").string() : "loadings";
  check_analyze_out(o.out_dir, o, config_path, a.force);
  o.max_scans = a.max_scans;
  o.split = a.split;
  const auto r = stages::analysis::analyze_run(o);
  for (const auto& f : r.files) std::cerr << "[analyze] wrote " << f << "\n";
  std::cout << r.summary.dump() << "\n";
}

}  // namespace

void register_analyze_command(CLI::App& app, GlobalOptions& global) {
  auto an = std::make_shared<AnalyzeArgs>();
  CLI::App* a = app.add_subcommand("analyze", "Expert loadings of a CML run (gates by beam and by distance) or an "
                                              "SMS run (gates by class), as CSV and PNG charts");
  a->add_option("--run,-r", an->run_dir, "Work dir of a cml/sms run (its config.json and checkpoints/last.ckpt)");
  a->add_option("--config,-c", an->config, "Config instead of <run>/config.json");
  a->add_option("--set", an->overrides, "Override a config value: --set key.path=value (repeatable)")->take_all();
  a->add_option("--checkpoint", an->checkpoint, "Checkpoint instead of <run>/checkpoints/last.ckpt");
  a->add_option("--out,-o", an->out, "Output folder (default <run>/loadings)");
  a->add_flag("--force", an->force, "Write into a non-empty --out that is not an earlier analyze output");
  a->add_option("--split", an->split, "Dataset to measure on: train (CML default) or val (SMS default)");
  a->add_option("--max-scans", an->max_scans, "Use only the first N scans (0 = all)")->capture_default_str()->check(CLI::NonNegativeNumber);
  a->callback([an, &global] { global.action = [an] { run_analyze(*an); }; });
}

}  // namespace limoe::tools

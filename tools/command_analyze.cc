// `limoe_train analyze`: expert loadings of a finished CML / SMS run; with --similarity, the
// feature-similarity maps of one or more checkpoints on one scan.
#include <array>
#include <filesystem>
#include <iostream>
#include <memory>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "stages/analysis/analyze.h"
#include "stages/analysis/similarity_maps.h"
#include "tools/commands.h"
#include "tools/output_checks.h"

namespace limoe::tools {
namespace fs = std::filesystem;

namespace {

struct AnalyzeArgs {
  std::string run_dir;
  std::string config;
  std::vector<std::string> overrides;
  std::vector<std::string> checkpoints;
  std::string out;
  std::string split;
  int64_t max_scans = 0;
  bool force = false;
  bool similarity = false;
  stages::analysis::SimilarityOptions sim;
  std::vector<double> query_xyz;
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
  if (a.checkpoints.size() > 1)
    throw std::invalid_argument("analyze: one --checkpoint for expert loadings (several only with --similarity)");
  o.checkpoint = a.checkpoints.empty() ? std::string() : a.checkpoints.front();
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

// --similarity: the output folder is never an input (a checkpoint, the scan or its folder, the
// image encoder) and, when non-empty, an earlier similarity output (similarity.json) or --force.
void run_similarity(const AnalyzeArgs& a) {
  stages::analysis::SimilarityOptions o = a.sim;
  o.checkpoints = a.checkpoints;
  if (o.checkpoints.empty() && !a.run_dir.empty()) o.checkpoints = {a.run_dir};
  if (o.checkpoints.empty()) throw std::invalid_argument("analyze --similarity: give --checkpoint (repeatable) or --run");
  if (!a.query_xyz.empty()) {
    if (a.query_xyz.size() != 3) throw std::invalid_argument("--query-xyz: expected three numbers X Y Z");
    if (o.query >= 0) throw std::invalid_argument("--query and --query-xyz: give one of them");
    o.query_xyz = std::array<double, 3>{a.query_xyz[0], a.query_xyz[1], a.query_xyz[2]};
  }
  if (!(o.range.fov_up > o.range.fov_down))
    throw std::invalid_argument("--fov-up " + std::to_string(o.range.fov_up) + " / --fov-down " +
                                std::to_string(o.range.fov_down) + ": the upper field of view must be above the lower");
  o.out_dir = !a.out.empty() ? a.out : !a.run_dir.empty() ? (fs::path(a.run_dir) / "similarity").string() : "similarity";
  std::vector<io::InputPath> inputs{{"--input", o.input}};
  for (const auto& c : o.checkpoints) inputs.push_back({"--checkpoint", checkpoint_file_of(c), true});
  if (!o.image_encoder.empty()) inputs.push_back({"--image-encoder", checkpoint_file_of(o.image_encoder), true});
  if (fs::is_regular_file(o.input)) inputs.push_back({"--input (the folder of the scan)", fs::path(o.input).parent_path().string(), true});
  io::refuse_output_over_inputs("--out", o.out_dir, inputs, false);
  io::refuse_foreign_output_folder("--out", o.out_dir, "similarity.json", "limoe_train analyze --similarity", a.force);
  const auto r = stages::analysis::write_similarity_maps(o);
  for (const auto& f : r.files) std::cerr << "[analyze] wrote " << f << "\n";
  std::cout << r.index["query"].dump() << "\n";
}

}  // namespace

void register_analyze_command(CLI::App& app, GlobalOptions& global) {
  auto an = std::make_shared<AnalyzeArgs>();
  CLI::App* a = app.add_subcommand("analyze", "Expert loadings of a CML run (gates by beam and by distance) or an "
                                              "SMS run (gates by class), as CSV and PNG charts; --similarity: "
                                              "feature-similarity maps (BEV, range image, camera images) of checkpoints");
  a->add_option("--run,-r", an->run_dir, "Work dir of a cml/sms run (its config.json and checkpoints/last.ckpt)");
  a->add_option("--config,-c", an->config, "Config instead of <run>/config.json");
  a->add_option("--set", an->overrides, "Override a config value: --set key.path=value (repeatable)")->take_all();
  a->add_option("--checkpoint", an->checkpoints, "Checkpoint instead of <run>/checkpoints/last.ckpt (--similarity: "
                                                 "repeatable; any stage-1, cml, probe, finetune or sms checkpoint)");
  a->add_option("--out,-o", an->out, "Output folder (default <run>/loadings)");
  a->add_flag("--force", an->force, "Write into a non-empty --out that is not an earlier analyze output");
  a->add_option("--split", an->split, "Dataset to measure on: train (CML default) or val (SMS default)");
  a->add_option("--max-scans", an->max_scans, "Use only the first N scans (0 = all)")->capture_default_str()->check(CLI::NonNegativeNumber);
  auto& so = an->sim;
  a->add_flag("--similarity", an->similarity, "Feature-similarity maps of one query point instead of expert loadings "
                                              "(docs/evaluation.md)");
  a->add_option("--input,-i", so.input, "--similarity: scan file, folder of scans or dataset root (its camera images "
                                        "give the image maps)");
  a->add_option("--scan", so.scan, "--similarity: which scan of a folder / dataset (0-based)")->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  a->add_option("--scan-id", so.scan_id, "--similarity: the scan's dataset id or file stem instead of --scan");
  a->add_option("--query", so.query, "--similarity: point row of the query (default: the point nearest the first "
                                     "camera's centre, else nearest (10, 0, 0))")->check(CLI::NonNegativeNumber);
  a->add_option("--query-xyz", an->query_xyz, "--similarity: the query is the point nearest X Y Z (metres)")->expected(3);
  a->add_option("--image-encoder", so.image_encoder, "--similarity: a stage-1 checkpoint whose image encoder + 2D head "
                                                     "give the pixel features for CML students");
  a->add_option("--bev-range", so.bev.range, "--similarity: BEV metres on each side")->capture_default_str()
      ->check(CLI::Range(0.01, 1.0e4));
  a->add_option("--bev-resolution", so.bev.resolution, "--similarity: BEV metres per pixel")->capture_default_str()
      ->check(CLI::Range(1.0e-3, 1.0e3));
  a->add_option("--bev-point-radius", so.bev.point_radius, "--similarity: BEV splat radius in pixels")
      ->capture_default_str()->check(CLI::Range(0, 64));
  a->add_option("--range-height", so.range.height, "--similarity: range image rows")->capture_default_str()
      ->check(CLI::Range(1, 4096));
  a->add_option("--range-width", so.range.width, "--similarity: range image columns")->capture_default_str()
      ->check(CLI::Range(1, 16384));
  a->add_option("--fov-up", so.range.fov_up, "--similarity: range image upper field of view, degrees")->capture_default_str();
  a->add_option("--fov-down", so.range.fov_down, "--similarity: range image lower field of view, degrees")->capture_default_str();
  a->add_option("--range-row-scale", so.range.row_scale, "--similarity: pixels per range image row")->capture_default_str()
      ->check(CLI::Range(1, 64));
  a->add_flag("--stretch", so.stretch, "--similarity: colours span each map's 2nd..98th percentile (default -1..1)");
  a->callback([an, &global] {
    global.action = [an] {
      if (an->similarity) run_similarity(*an);
      else run_analyze(*an);
    };
  });
}

}  // namespace limoe::tools

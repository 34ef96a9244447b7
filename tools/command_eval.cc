// `limoe_train eval` (mIoU table + JSON of any segmentor checkpoint on any dataset and split, or
// the Robo3D robustness run over a `corrupt` output folder) and `limoe_train infer` (.label
// predictions, PLY, BEV pictures of predictions and errors).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "limoe/io/atomic_file.h"
#include "limoe/io/progress.h"
#include "limoe/metrics/robustness.h"
#include "stages/eval/evaluate.h"
#include "stages/eval/precision.h"
#include "stages/eval/predict.h"
#include "stages/eval/segmentor.h"
#include "tools/commands.h"
#include "tools/eval_options.h"
#include "tools/output_checks.h"

namespace limoe::tools {
namespace {
namespace fs = std::filesystem;

struct EvalArgs {
  std::string checkpoint, data, split = "all", out, layout = "auto", label_map, label_dir = "labels", version;
  std::vector<std::string> sequences;
  std::string robustness, baseline;
  int64_t max_scans = 0, tta = 1, sweeps = -1;
  bool confusion = false, quiet = false, force = false;
  std::string precision = "fp32";
};

// Every path eval reads, for the --out check.
std::vector<io::InputPath> eval_inputs(const EvalArgs& a) {
  return {{"--checkpoint", checkpoint_file_of(a.checkpoint)}, {"--data", a.data}, {"--robustness", a.robustness},
          {"--baseline", fs::exists(a.baseline) ? a.baseline : std::string()},
          {"--label-map", fs::exists(a.label_map) ? a.label_map : std::string()},
          {"--split", fs::exists(a.split) ? a.split : std::string()}};
}

stages::EvalData eval_data(const EvalArgs& a) {
  stages::EvalData d;
  d.spec.root = a.data;
  d.spec.layout = a.layout;
  d.spec.label_map = a.label_map;
  d.spec.label_dir = a.label_dir;
  d.spec.version = a.version;
  d.spec.sequences = a.sequences;
  d.split = a.split;
  d.max_scans = a.max_scans;
  d.tta = a.tta;
  d.sweeps = a.sweeps;
  return d;
}

void describe(const stages::LoadedSegmentor& s) {
  std::string nets;
  for (const auto& n : s.net_names) nets += (nets.empty() ? "" : ", ") + n;
  std::cout << "checkpoint " << s.path << ": " << s.stage << " (" << nets << "), " << s.num_classes << " classes, step "
            << s.step << (s.precision == "fp32" ? "" : ", precision " + s.precision) << "\n";
}

void run_eval(const EvalArgs& a) {
  if (a.checkpoint.empty()) throw std::invalid_argument("eval: --checkpoint is required");
  if (!a.out.empty()) check_output_file("--out", a.out, eval_inputs(a), a.force);
  const stages::LoadedSegmentor model = stages::with_precision(stages::load_segmentor(a.checkpoint), a.precision, "eval");
  describe(model);
  nlohmann::json j;
  if (!a.robustness.empty()) {
    std::unique_ptr<io::Progress> bar;
    std::string current;
    const auto progress = [&](const std::string& set, const stages::EvalProgress& p) {
      if (a.quiet) return;
      if (set != current) {
        if (bar) bar->finish();
        bar = std::make_unique<io::Progress>("eval " + set, p.total);
        current = set;
      }
      bar->update(p.done, p.id);
    };
    stages::EvalData clean = eval_data(a);
    const stages::RobustnessRun run = stages::evaluate_robustness(model, a.robustness, clean, a.baseline, progress);
    if (bar) bar->finish();
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", 100.0 * run.clean.confusion.miou());
    std::cout << "clean (" << run.clean.dataset << ", " << run.clean.scans << " scans): mIoU " << buf << "\n";
    std::cout << metrics::format_robustness_table(run.report);
    j = run.to_json();
  } else {
    if (a.data.empty()) {
      // The checkpoint's own validation data (else its training data) by default.
      const auto& data = model.config.at("data");
      const auto& part = data.contains("val") && !data["val"].is_null() ? data["val"] : data["train"];
      EvalArgs b = a;
      b.data = part.value("root", std::string());
      if (b.label_map.empty()) b.label_map = part.value("label_map", std::string());
      if (b.layout == "auto") b.layout = part.value("layout", std::string("auto"));
      if (b.sequences.empty()) b.sequences = part.value("sequences", std::vector<std::string>{});
      if (b.label_dir == "labels") b.label_dir = part.value("label_dir", std::string("labels"));
      if (b.data.empty()) throw std::invalid_argument("eval: --data is required (the checkpoint names no data root)");
      std::cout << "data: " << b.data << " (from the checkpoint's config; --data to choose)\n";
      return run_eval(b);
    }
    std::unique_ptr<io::Progress> bar;
    const auto progress = [&](const stages::EvalProgress& p) {
      if (a.quiet) return;
      if (!bar) bar = std::make_unique<io::Progress>("eval", p.total);
      bar->update(p.done, p.id);
    };
    const stages::EvalResult r = stages::evaluate_segmentor(model, eval_data(a), progress);
    if (bar) bar->finish();
    std::cout << stages::format_eval_table(r, a.confusion);
    j = r.to_json();
  }
  j["checkpoint"] = model.path;
  j["stage"] = model.stage;
  j["nets"] = model.net_names;
  j["step"] = model.step;
  if (!a.out.empty()) {
    io::write_text_atomically(a.out, j.dump(2) + "\n");
    std::cout << "wrote " << a.out << "\n";
  }
}

struct InferArgs {
  std::string checkpoint;
  stages::InferOptions options;
  bool force = false;
  std::string precision = "fp32";
};

// infer writes <out>/<scan>.label (and .ply, _pred.png, _error.png, predictions.json): the output
// folder must not be (or lie inside) the input, the folder of an input scan (its .label ground
// truth sits beside it) or the labels/ folder next to it; a non-empty folder must be an earlier
// infer output (predictions.json) unless --force.
void check_infer_output(const InferArgs& a) {
  const std::string& out = a.options.output;
  const fs::path in(a.options.input);
  std::vector<io::InputPath> inputs{{"--checkpoint", checkpoint_file_of(a.checkpoint)}, {"--input", a.options.input}};
  const fs::path scans = fs::is_directory(in) ? in : in.parent_path();
  if (!fs::is_directory(in) && !scans.empty()) inputs.push_back({"--input (the folder of the scan)", scans.string(), true});
  if (!scans.empty() && fs::is_directory(scans.parent_path() / "labels"))
    inputs.push_back({"--input (its labels/ folder)", (scans.parent_path() / "labels").string(), true});
  if (fs::exists(a.options.label_map)) inputs.push_back({"--label-map", a.options.label_map});
  io::refuse_output_over_inputs("--out", out, inputs, false);
  io::refuse_foreign_output_folder("--out", out, "predictions.json", "limoe_train infer", a.force);
}

void run_infer(InferArgs a) {
  if (a.checkpoint.empty()) throw std::invalid_argument("infer: --checkpoint is required");
  if (!fs::exists(a.options.input)) throw std::invalid_argument("--input " + a.options.input + ": no such scan file or folder");
  check_infer_output(a);
  if (a.options.bev) {
    const double side = std::round(2.0 * a.options.bev_options.range / a.options.bev_options.resolution);
    if (side < 1 || side > 16384)
      throw std::invalid_argument("--bev-range " + std::to_string(a.options.bev_options.range) + " / --bev-resolution " +
                                  std::to_string(a.options.bev_options.resolution) + ": the BEV picture would be " +
                                  std::to_string(static_cast<long long>(side)) + " pixels wide; expected 1 to 16384");
  }
  const stages::LoadedSegmentor model = stages::with_precision(stages::load_segmentor(a.checkpoint), a.precision, "infer");
  describe(model);
  std::unique_ptr<io::Progress> bar;
  const stages::InferSummary s = stages::run_inference(model, a.options, [&](const stages::EvalProgress& p) {
    if (!bar) bar = std::make_unique<io::Progress>("infer", p.total);
    bar->update(p.done, p.id);
  });
  if (bar) bar->finish();
  int64_t errors = 0;
  for (const auto& r : s.scans) errors += r.error_file.empty() ? 0 : 1;
  std::cout << "predicted " << s.scans.size() << " scans (" << s.points << " points) into " << a.options.output << " in "
            << s.seconds << " s (model " << s.forward_seconds << " s"
            << (a.options.tta > 1 ? ", TTA " + std::to_string(a.options.tta) + " views" : "") << "): "
            << (a.options.submission.format == "nuscenes" ? "nuScenes lidarseg submission" : ".label")
            << (a.options.ply ? ", .ply" : "")
            << (a.options.bev ? ", _pred.png" : "") << (errors ? ", " + std::to_string(errors) + " _error.png" : "")
            << "\n";
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : s.scans)
    j.push_back({{"id", r.id}, {"points", r.points}, {"label", r.label_file}, {"ply", r.ply_file}, {"bev", r.bev_file},
                 {"error", r.error_file}});
  io::write_text_atomically((fs::path(a.options.output) / "predictions.json").string(),
                            nlohmann::json({{"checkpoint", model.path}, {"scans", j}}).dump(2) + "\n");
}

}  // namespace

void register_eval_commands(CLI::App& app, GlobalOptions& global) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* e = app.add_subcommand("eval", "mIoU, per-class IoU, accuracy and confusion matrix of a probe / finetune / "
                                           "sms checkpoint on any dataset and split; --robustness: mCE / mRR over a "
                                           "`corrupt` output folder");
  e->add_option("--checkpoint,-c", a->checkpoint, "Checkpoint file or work folder (its checkpoints/last.ckpt)")->required();
  e->add_option("--data,-d", a->data, "Dataset root (default: the checkpoint's data.val, else data.train); with "
                                      "--robustness: the clean set (default: the manifest's input)");
  e->add_option("--split", a->split, "all | train | val | test (SemanticKITTI sequences or nuScenes scenes) | mini_train | mini_val | "
                "slidr_mini_train | slidr_mini_val (nuScenes) | a split file")->capture_default_str();
  e->add_option("--layout", a->layout, "auto | kitti | nuscenes")->capture_default_str();
  e->add_option("--label-map", a->label_map, "Label map of the data (name or JSON path; default: the dataset's)");
  e->add_option("--label-dir", a->label_dir, "KITTI layout: label folder name (e.g. velodyne)")->capture_default_str();
  e->add_option("--sequences", a->sequences, "KITTI layout: sequences to use (default all / the split's)");
  e->add_option("--version", a->version, "nuScenes layout: table folder (e.g. v1.0-mini)");
  e->add_option("--max-scans", a->max_scans, "Only the first N selected scans (0: all)")->capture_default_str()->check(CLI::NonNegativeNumber);
  e->add_option("--out,-o", a->out, "Write the results as JSON here (atomically; never an input)");
  e->add_flag("--force", a->force, "Replace an existing --out file");
  e->add_flag("--confusion", a->confusion, "Print the confusion matrix too (always in the JSON)");
  e->add_option("--robustness", a->robustness, "Folder written by `limoe_train corrupt` (holds corruptions.json)");
  e->add_option("--baseline", a->baseline, "Robustness baseline (name or JSON path; default: MinkUNet-18 of the "
                                           "manifest's benchmark)");
  e->add_flag("--quiet,-q", a->quiet, "No progress bar");
  add_tta_option(e, a->tta);
  e->add_option("--sweeps", a->sweeps, "Earlier sweeps merged into each scan (-1: the checkpoint's data.train.sweeps; "
                                       "the metric counts key-frame points only)")->capture_default_str()->check(CLI::Range(-1, 30));
  e->add_option("--precision", a->precision, stages::kPrecisionHelp)->capture_default_str()->check(CLI::IsMember({"fp32", "bf16"}));
  e->callback([a, &global] { global.action = [a] { run_eval(*a); }; });

  auto b = std::make_shared<InferArgs>();
  CLI::App* i = app.add_subcommand("infer", "Predict a folder of scans (or one scan, or a dataset): SemanticKITTI "
                                            ".label files, optional PLY and BEV pictures of predictions and errors");
  i->add_option("--checkpoint,-c", b->checkpoint, "Checkpoint file or work folder")->required();
  i->add_option("--input,-i", b->options.input, "Scan file (*.bin / *.pcd.bin / *.pcd / *.ply / *.npy), folder of scans or dataset root")->required();
  i->add_option("--out,-o", b->options.output, "Output folder (never the input's folder or its labels/)")->required();
  i->add_flag("--force", b->force, "Write into a non-empty --out folder that is not an earlier infer output");
  i->add_flag("--ply", b->options.ply, "Also write <scan>.ply (binary, x y z + class colours)");
  i->add_flag("--bev", b->options.bev, "Also write <scan>_pred.png and, with ground truth, <scan>_error.png");
  i->add_option("--bev-range", b->options.bev_options.range, "BEV: metres on each side")
      ->capture_default_str()->check(CLI::Range(0.01, 1.0e4));
  i->add_option("--bev-resolution", b->options.bev_options.resolution, "BEV: metres per pixel")
      ->capture_default_str()->check(CLI::Range(1.0e-3, 1.0e3));
  i->add_option("--bev-point-radius", b->options.bev_options.point_radius, "BEV: splat radius in pixels")
      ->capture_default_str()->check(CLI::Range(0, 64));
  i->add_option("--label-map", b->options.label_map, "Label map for the raw ids (default: the checkpoint's)");
  i->add_option("--label-dir", b->options.label_dir, "Dataset roots: label folder name")->capture_default_str();
  i->add_option("--sequences", b->options.sequences, "Dataset roots: sequences (default all)");
  i->add_option("--max-scans", b->options.max_scans, "Only the first N scans (0: all)")->capture_default_str()->check(CLI::NonNegativeNumber);
  add_tta_option(i, b->options.tta);
  i->add_option("--sweeps", b->options.sweeps, "Dataset roots: earlier sweeps merged into each scan (-1: the checkpoint's "
                                               "data.train.sweeps); only key-frame points are predicted")
      ->capture_default_str()->check(CLI::Range(-1, 30));
  add_submission_options(i, b->options.submission, b->options.version);
  i->add_option("--precision", b->precision, stages::kPrecisionHelp)->capture_default_str()->check(CLI::IsMember({"fp32", "bf16"}));
  i->callback([b, &global] { global.action = [b] { run_infer(*b); }; });
}

}  // namespace limoe::tools

// `limoe_train corrupt`: a Robo3D-style corrupted copy of a SemanticKITTI- or nuScenes-layout dataset.
#include <filesystem>
#include <iostream>

#include "limoe/corrupt/corrupt_dataset.h"
#include "limoe/corrupt/corruption_registry.h"
#include "limoe/io/progress.h"
#include "tools/commands.h"
#include "tools/output_checks.h"

namespace limoe::tools {
namespace {

struct CorruptArgs {
  std::string input, output, label_map, label_dir = "labels", benchmark, layout = "auto", version;
  std::string laser_calibration;
  std::vector<std::string> sequences{"08"};
  std::vector<std::string> corruptions, severities;
  uint64_t seed = 1205;
  int64_t max_scans = -1;
  int64_t threads = 0;
  bool skip_existing = false, list = false, force = false;
};

void run_corrupt(const CorruptArgs& a) {
  if (a.list) {
    const auto bench = corrupt::parse_benchmark(a.benchmark.empty() ? "semantickitti-c" : a.benchmark);
    for (const auto& name : corrupt::corruption_names())
      for (int s = 0; s < corrupt::kNumSeverities; ++s)
        std::cout << name << "/" << corrupt::severity_name(static_cast<corrupt::Severity>(s)) << ": "
                  << corrupt::describe_setting(name, static_cast<corrupt::Severity>(s), bench) << "\n";
    return;
  }
  if (a.input.empty() || a.output.empty()) throw std::invalid_argument("corrupt: --input and --output are required");
  if (!std::filesystem::exists(a.input)) throw std::invalid_argument("--input " + a.input + ": no such dataset folder");
  io::refuse_output_over_inputs("--output", a.output,
                                {{"--input", a.input},
                                 {"--laser-calibration", a.laser_calibration},
                                 {"--label-map", std::filesystem::exists(a.label_map) ? a.label_map : std::string()}},
                                true);
  io::refuse_foreign_output_folder("--output", a.output, "corruptions.json", "limoe_train corrupt",
                                   a.force || a.skip_existing);
  corrupt::CorruptOptions o;
  o.input_root = a.input;
  o.output_root = a.output;
  o.sequences = a.sequences.size() == 1 && a.sequences[0] == "all" ? std::vector<std::string>{} : a.sequences;
  o.label_map = a.label_map;
  o.layout = a.layout;
  o.version = a.version;
  o.label_dir = a.label_dir;
  o.corruptions = a.corruptions;
  for (const auto& s : a.severities) o.severities.push_back(corrupt::parse_severity(s));
  // The parameter table follows the layout unless chosen: nuScenes inputs get nuScenes-C's.
  bool nuscenes = a.layout == "nuscenes";
  if (a.layout == "auto" && !std::filesystem::is_directory(std::filesystem::path(a.input) / "sequences") &&
      std::filesystem::is_directory(a.input))
    for (const auto& e : std::filesystem::directory_iterator(a.input))
      nuscenes = nuscenes || (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0);
  o.benchmark = corrupt::parse_benchmark(!a.benchmark.empty() ? a.benchmark : nuscenes ? "nuscenes-c" : "semantickitti-c");
  if (nuscenes) o.num_rings = 32;
  o.seed = a.seed;
  o.laser_calibration = a.laser_calibration;
  o.max_scans = a.max_scans;
  o.threads = a.threads > 0 ? a.threads : 2;
  o.skip_existing = a.skip_existing;
  std::unique_ptr<io::Progress> bar;
  o.progress = [&bar](const corrupt::CorruptProgress& p) {
    if (!bar) bar = std::make_unique<io::Progress>("corrupt", p.scans_total);
    bar->update(p.scans_done, p.last_scan);
  };
  const corrupt::CorruptSummary summary = corrupt::write_corrupted_dataset(o);
  if (bar) bar->finish();
  std::cout << "corrupted " << summary.scans << " scans into " << summary.settings.size() << " settings under " << a.output
            << " (corrupted points written with raw id " << summary.ignore_raw_id << " = ignore)\n";
  for (const auto& s : summary.settings)
    std::cout << "  " << s.corruption << "/" << corrupt::severity_name(s.severity) << ": " << s.points_in << " -> "
              << s.points_out << " points, " << s.points_relabelled << " relabelled ignore\n";
}

}  // namespace

void register_corrupt_commands(CLI::App& app, GlobalOptions& global) {
  auto a = std::make_shared<CorruptArgs>();
  CLI::App* c = app.add_subcommand("corrupt", "Write a Robo3D-style corrupted copy of a dataset (SemanticKITTI-C or "
                                              "nuScenes-C layout)");
  c->add_option("--input,-i", a->input, "Dataset root holding sequences/ (KITTI) or v1.0-*/ (nuScenes)");
  c->add_option("--output,-o", a->output, "Output root: <out>/<corruption>/<severity>/sequences/... (never inside "
                                          "the input; a non-empty folder must be an earlier corrupt output)");
  c->add_option("--sequences", a->sequences, "Sequences to corrupt ('all' for every one)")->capture_default_str();
  c->add_option("--corruptions", a->corruptions, "Subset of: fog wet_ground snow motion_blur beam_missing crosstalk incomplete_echo cross_sensor (default all)");
  c->add_option("--severities", a->severities, "Subset of light moderate heavy (default all)");
  c->add_option("--benchmark", a->benchmark, "Parameter set: semantickitti-c or nuscenes-c (default: by layout)");
  c->add_option("--layout", a->layout, "auto | kitti | nuscenes")->capture_default_str();
  c->add_option("--version", a->version, "nuScenes: table folder (default: the only v1.0-*)");
  c->add_option("--label-map", a->label_map, "Label map (name or JSON path; default: dataset.json's, else the layout's)");
  c->add_option("--label-dir", a->label_dir, "Label folder name (e.g. velodyne)")->capture_default_str();
  c->add_option("--laser-calibration", a->laser_calibration, "HDL-64E calibration YAML for snow");
  c->add_option("--seed", a->seed, "Seed (Robo3D used 1205)")->capture_default_str();
  c->add_option("--max-scans", a->max_scans, "Only the first N scans (< 0: all)")->capture_default_str();
  c->add_option("--workers", a->threads, "Worker threads (0: 2)")->capture_default_str()->check(CLI::Range(int64_t{0}, int64_t{256}));
  c->add_flag("--force", a->force, "Write into a non-empty --output folder that is not an earlier corrupt output");
  c->add_flag("--skip-existing", a->skip_existing, "Keep outputs that already exist (resume)");
  c->add_flag("--list", a->list, "List the 24 settings with their parameters and exit");
  c->callback([a, &global] { global.action = [a] { run_corrupt(*a); }; });
}

}  // namespace limoe::tools

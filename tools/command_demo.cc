// `limoe_train demo`: the main job on the built-in synthetic world.
// Today: generate a small nuscenes-like dataset, read it back through the readers and print its
// summary. The three LiMoE stages join here as they land (docs/demo.md tracks what runs).
#include <filesystem>
#include <iostream>

#include "tools/commands.h"
#include "tools/data_commands.h"

namespace limoe::tools {
namespace {

struct DemoArgs {
  std::string out = "demo_out";
  int64_t scans = 20;
  uint64_t seed = 0;
};

void run_demo(const DemoArgs& a) {
  namespace fs = std::filesystem;
  const fs::path data_dir = fs::path(a.out) / "data";
  std::cout << "== demo step 1/1: synthetic world -> " << data_dir.string() << "\n";
  GenerateArgs g;
  g.out = data_dir.string();
  g.preset = "nuscenes-like";
  g.layout = "kitti";
  g.scans = a.scans;
  g.seed = a.seed;
  run_generate(g);
  std::cout << "== reading it back through the SemanticKITTI-layout reader\n";
  InspectArgs i;
  i.path = data_dir.string();
  i.label_map = "synthetic";
  run_inspect(i);
}

}  // namespace

void register_demo_command(CLI::App& app, GlobalOptions& global) {
  auto args = std::make_shared<DemoArgs>();
  CLI::App* d = app.add_subcommand("demo", "Run the LiMoE pipeline on the built-in synthetic world");
  d->add_option("--out,-o", args->out, "Work folder for data, checkpoints and reports")->capture_default_str();
  d->add_option("--scans", args->scans, "Synthetic scans to generate")->capture_default_str()->check(CLI::PositiveNumber);
  d->add_option("--seed", args->seed, "Random seed")->capture_default_str();
  d->callback([args, &global] { global.action = [args] { run_demo(*args); }; });
}

}  // namespace limoe::tools

// `limoe_train plot RUN_DIR`: PNG curves of loss, lr and validation mIoU (stages/engine/run_plots.h).
#include <filesystem>
#include <iostream>
#include <memory>

#include "stages/engine/run_plots.h"
#include "tools/commands.h"

namespace limoe::tools {

void register_plot_command(CLI::App& app, GlobalOptions& global) {
  struct Args {
    std::string run_dir, out;
  };
  auto args = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "plot", "Draw a run's training curves (loss.png, lr.png, val_miou.png) from its metrics.jsonl and eval.jsonl");
  c->add_option("run_dir", args->run_dir, "Training work folder (holds metrics.jsonl)")->required();
  c->add_option("--out,-o", args->out, "Output folder (default: RUN_DIR/plots)");
  c->callback([args, &global] {
    global.action = [args] {
      const stages::RunCurves curves = stages::read_run_curves(args->run_dir);
      const std::string out =
          args->out.empty() ? (std::filesystem::path(args->run_dir) / "plots").string() : args->out;
      for (const auto& path : stages::write_run_plots(curves, out)) std::cout << "wrote " << path << "\n";
    };
  });
}

}  // namespace limoe::tools

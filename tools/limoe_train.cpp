// limoe_train: the one binary of LiMoE-cpp. Parses the command line and hands off to a subcommand.
#include <exception>
#include <iostream>

#include "limoe/io/process_setup.h"
#include "limoe/io/runtime.h"
#include "tools/commands.h"

int main(int argc, char** argv) {
  limoe::io::prepare_process(argv);
  CLI::App app{"LiMoE-cpp: mixture of LiDAR representation learners (train, evaluate, export)"};
  app.require_subcommand(0, 1);
  limoe::tools::GlobalOptions global;
  app.add_option("--threads", global.threads, "Threads for ATen and OpenBLAS (<= 0: all cores)")
      ->default_val(0);
  bool show_version = false;
  app.add_flag("--version", show_version, "Print versions, the BLAS in use and exit");
  limoe::tools::register_info_commands(app, global);
  limoe::tools::register_models_command(app, global);
  limoe::tools::register_data_commands(app, global);
  limoe::tools::register_demo_command(app, global);
  limoe::tools::register_bench_commands(app, global);
  limoe::tools::register_corrupt_commands(app, global);
  limoe::tools::register_eval_commands(app, global);
  limoe::tools::register_export_command(app, global);
  limoe::tools::register_stage_commands(app, global);
  limoe::tools::register_analyze_command(app, global);
  limoe::tools::register_convert_command(app, global);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    limoe::io::configure_threads(global.threads);
    if (show_version) {
      std::cout << limoe::io::runtime_summary();
      return 0;
    }
    if (!global.action) {
      std::cout << app.help();
      return 0;
    }
    global.action();
  } catch (const std::exception& e) {
    std::cerr << "limoe_train: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

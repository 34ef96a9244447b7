// limoe_train: the one binary of LiMoE-cpp. Parses the command line and hands off to a subcommand.
// Every failure leaves through one path (docs/reliability.md section 3): one paragraph
// "limoe_train <subcommand>: <message>" on stderr, LibTorch's C++ backtrace cut off unless --debug,
// exit 1 (2 for usage errors, 128 + signal for a run stopped by SIGINT / SIGTERM).
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>
#include <thread>

#include "limoe/io/error_text.h"
#include "limoe/io/interrupt.h"
#include "limoe/io/process_setup.h"
#include "limoe/io/runtime.h"
#include "tools/cli_checks.h"
#include "tools/commands.h"

namespace {

std::string g_command = "limoe_train";  // "limoe_train <subcommand...>" once parsed
bool g_debug = false;

// "bench data" for nested subcommands.
std::string selected_subcommands(const CLI::App& app) {
  std::string out;
  for (const CLI::App* sub : app.get_subcommands()) {
    out += " " + sub->get_name();
    out += selected_subcommands(*sub);
  }
  return out;
}

// The message without LibTorch's C++ backtrace (unless --debug) and without a repeated
// "<subcommand>: " prefix.
std::string clean_message(const std::string& message, const std::string& subcommand) {
  std::string m = limoe::io::clean_error_text(message, g_debug);
  if (!subcommand.empty() && m.rfind(subcommand + ": ", 0) == 0) m.erase(0, subcommand.size() + 2);
  return m;
}

void report(const std::string& message) {
  const std::string sub = g_command.size() > 12 ? g_command.substr(12) : std::string();
  const auto space = sub.find(' ');
  std::cerr << g_command << ": " << clean_message(message, space == std::string::npos ? sub : sub.substr(0, space))
            << "\n" << std::flush;
}

// An exception that escaped a thread or a destructor: the same one paragraph, exit 1, no SIGABRT
// (--debug aborts as before, for a core file).
[[noreturn]] void on_terminate() {
  std::string what = "internal error: terminate called without an active exception";
  if (auto e = std::current_exception()) {
    try {
      std::rethrow_exception(e);
    } catch (const std::exception& x) {
      what = std::string("internal error: ") + x.what();
    } catch (...) {
      what = "internal error: an exception of unknown type";
    }
  }
  report(what);
  if (g_debug) std::abort();
  std::_Exit(1);
}

}  // namespace

int main(int argc, char** argv) {
  limoe::io::prepare_process(argv);
  std::set_terminate(on_terminate);
  CLI::App app{"LiMoE-cpp: mixture of LiDAR representation learners (train, evaluate, export)"};
  app.require_subcommand(0, 1);
  limoe::tools::GlobalOptions global;
  app.add_option("--threads", global.threads,
                 "Threads for ATen and OpenBLAS (0: all cores; 1 to 4096, more than the cores is clamped to them)")
      ->default_val(0)
      ->check(CLI::Range(0, 4096));
  bool show_version = false;
  app.add_flag("--version", show_version, "Print versions, the BLAS in use and exit");
  app.add_flag("--debug", g_debug, "On an error, print the full message with LibTorch's C++ backtrace");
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
  limoe::tools::register_splits_command(app, global);
  limoe::tools::register_plot_command(app, global);
  limoe::tools::add_numeric_checks(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    g_command += selected_subcommands(app);
    report(std::string(e.what()) + "\nRun with --help for more information.");
    return 2;
  }
  g_command += selected_subcommands(app);
  try {
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    if (global.threads > cores) {
      std::cerr << g_command << ": note: --threads " << global.threads << " is more than the " << cores
                << " cores; using " << cores << "\n";
      global.threads = cores;
    }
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
  } catch (const limoe::io::Interrupted& e) {
    report(e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    report(e.what());
    return 1;
  }
  return 0;
}

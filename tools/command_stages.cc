// The option plumbing every training subcommand shares (tools/stage_cli.h) and the subcommands
// themselves, one per registered stage (stages/registry.h).
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/console_log.h"
#include "limoe/io/runtime.h"
#include "stages/engine/distributed.h"
#include "stages/engine/launcher.h"
#include "stages/registry.h"
#include "tools/commands.h"
#include "tools/output_checks.h"
#include "tools/stage_cli.h"

namespace limoe::tools {
namespace fs = std::filesystem;

namespace {

// This process's argv as the kernel holds it (main's argv is not passed down to subcommands).
std::vector<std::string> own_command_line() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::vector<std::string> out;
  std::string arg;
  while (std::getline(in, arg, '\0')) out.push_back(arg);
  if (out.empty()) throw std::runtime_error("--nproc: cannot read /proc/self/cmdline");
  return out;
}

std::string default_work_dir(const std::string& config) {
  return (fs::path("work_dirs") / fs::path(config).stem()).string();
}

}  // namespace

void add_stage_options(CLI::App* cmd, StageCliArgs& a) {
  cmd->add_option("--config,-c", a.config, "JSON config (see configs/ and docs/config.md)")->required();
  cmd->add_option("--set", a.overrides, "Override a config value: --set key.path=value (repeatable, JSON values)")
      ->take_all();
  cmd->add_option("--work-dir,-w", a.work_dir, "Output folder (checkpoints/, metrics.jsonl, config.json); "
                                                "default work_dirs/<config name>");
  cmd->add_option("--resume", a.resume, "\"auto\" (the work folder's last checkpoint if any), a checkpoint file "
                                        "or a work folder");
  cmd->add_option("--nproc", a.nproc, "Start N local processes (data parallel over c10d/Gloo)")
      ->capture_default_str()->check(CLI::Range(1, 256));
  cmd->add_option("--world-size", a.world_size, "Processes in the whole (multi-host) run")
      ->capture_default_str()->check(CLI::Range(1, 65536));
  cmd->add_option("--rank", a.rank, "This process's rank in [0, world size)")->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--master-addr", a.master_addr, "Address of rank 0 (it hosts the TCP store)")->capture_default_str();
  cmd->add_option("--master-port", a.master_port, "Port of rank 0's TCP store")->capture_default_str()->check(CLI::Range(0, 65535));
  cmd->add_flag("--quiet,-q", a.quiet, "No progress bar or periodic progress lines");
}

void run_stage_command(const std::string& stage, const StageCliArgs& a, const GlobalOptions& global,
                       const std::function<void(StageRun&)>& body) {
  if (a.nproc > 1) {
    if (a.world_size > 1) throw std::runtime_error(stage + ": --nproc and --world-size exclude each other");
    std::vector<std::string> args = own_command_line();
    std::vector<char*> argv;
    for (auto& s : args) argv.push_back(s.data());
    argv.push_back(nullptr);
    const int rc = stages::launch_local_processes(a.nproc, static_cast<int>(args.size()), argv.data());
    if (rc != 0) throw std::runtime_error(stage + ": a rank of the " + std::to_string(a.nproc) + "-process run failed (exit " +
                                          std::to_string(rc) + ")");
    return;
  }
  if (a.rank < 0 || a.rank >= a.world_size)
    throw std::runtime_error(stage + ": --rank " + std::to_string(a.rank) + " outside [0, " + std::to_string(a.world_size) + ")");
  if (global.threads <= 0 && a.world_size > 1 && std::getenv("LIMOE_WORLD_SIZE")) {
    // Local ranks share the machine: split the cores instead of oversubscribing them.
    const int cores = static_cast<int>(std::max(1L, sysconf(_SC_NPROCESSORS_ONLN)));
    io::configure_threads(std::max(1, cores / a.world_size));
  }
  StageRun run;
  run.source = a.config;
  run.config = config::resolve_config(a.config, a.overrides);
  run.options.work_dir = a.work_dir.empty() ? default_work_dir(a.config) : a.work_dir;
  check_work_dir(run.options.work_dir, run.config);
  run.options.resume = a.resume;
  run.options.resolved_config = run.config;
  run.options.progress = !a.quiet;
  if (a.world_size > 1) run.options.distributed = stages::init_distributed(a.world_size, a.rank, a.master_addr, a.master_port);
  // <work_dir>/console.log: what the lead rank shows on the console (docs/training.md).
  std::unique_ptr<io::ConsoleLog> console;
  if (a.rank == 0) {
    std::string command;
    for (const auto& arg : own_command_line()) command += (command.empty() ? "" : " ") + arg;
    console = std::make_unique<io::ConsoleLog>((fs::path(run.options.work_dir) / "console.log").string(), command);
  }
  try {
    body(run);
  } catch (const std::exception& e) {
    if (console) console->record_error(e.what());  // the console shows it after the log has closed
    throw;
  }
}

void register_stage_commands(CLI::App& app, GlobalOptions& global) {
  for (const auto& stage : stages::registered_stages()) {
    auto args = std::make_shared<StageCliArgs>();
    CLI::App* cmd = app.add_subcommand(stage.name, stage.summary);
    add_stage_options(cmd, *args);
    const std::string name = stage.name;
    cmd->callback([args, &global, name] {
      global.action = [args, &global, name] {
        run_stage_command(name, *args, global, [name](StageRun& run) {
          const nlohmann::json eval = stages::run_stage(name, run.config, run.source, run.options);
          if (!eval.is_null()) std::cout << eval.dump() << "\n";
        });
      };
    });
  }
}

}  // namespace limoe::tools

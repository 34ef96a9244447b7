// The options every training subcommand shares (pretrain, pretrain-2d, probe, finetune): config
// and overrides, work folder, resume, and the data-parallel flags wired to stages/engine/launcher.h and
// stages/engine/distributed.h. Not for: any stage's own work (stages/).
#pragma once

#include <CLI/CLI.hpp>

#include <nlohmann/json.hpp>

#include <memory>
#include <string>
#include <vector>

#include "stages/engine/trainer.h"
#include "tools/commands.h"

namespace limoe::tools {

struct StageCliArgs {
  std::string config;
  std::vector<std::string> overrides;  // --set k=v, in order
  std::string work_dir;                // "" = work_dirs/<config file stem>
  std::string resume;                  // "", "auto" or a checkpoint / work folder
  int nproc = 1;
  int world_size = 1;
  int rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  bool quiet = false;                  // no progress bar / lines
};

// Adds --config, --set, --work-dir, --resume, --nproc, --world-size, --rank, --master-addr,
// --master-port, --quiet to `cmd`.
void add_stage_options(CLI::App* cmd, StageCliArgs& args);

// What a subcommand needs to build its task and trainer.
struct StageRun {
  nlohmann::json config;          // resolved (bases + --set)
  std::string source;             // the config path, for error messages
  stages::RunOptions options;     // work_dir, resume, resolved config, distributed
};

// Runs `body` for the subcommand `stage`: with --nproc N > 1 re-executes this command line as N
// local ranks and waits (throws when a rank fails); otherwise resolves the config, joins the
// process group when --world-size > 1, and calls body(run). Threads: without --threads, a rank
// of an N-process local run uses cores / N threads.
void run_stage_command(const std::string& stage, const StageCliArgs& args, const GlobalOptions& global,
                       const std::function<void(StageRun&)>& body);

}  // namespace limoe::tools

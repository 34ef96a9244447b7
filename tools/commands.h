// The subcommands of limoe_train: each command_*.cc registers one (or a few related) on the app.
// Not for: the work itself, which lives in limoe/, backbones/ and stages/; commands only parse
// arguments, call the library and print.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

namespace limoe::tools {

// Options every subcommand shares.
// A subcommand's parse callback only stores its work in `action`; main() runs it after the
// process-wide setup (threads), so that every command runs under the same runtime.
struct GlobalOptions {
  int threads = 0;  // <= 0: all cores
  std::function<void()> action;
};

void register_info_commands(CLI::App& app, GlobalOptions& global);   // info, config
void register_models_command(CLI::App& app, GlobalOptions& global);  // models
void register_data_commands(CLI::App& app, GlobalOptions& global);   // generate, inspect
void register_bench_commands(CLI::App& app, GlobalOptions& global);  // bench data
void register_demo_command(CLI::App& app, GlobalOptions& global);    // demo
void register_corrupt_commands(CLI::App& app, GlobalOptions& global); // corrupt
void register_eval_commands(CLI::App& app, GlobalOptions& global);    // eval, infer
void register_export_command(CLI::App& app, GlobalOptions& global);    // export
// pretrain-2d, pretrain, probe, finetune, cml, sms: one per stage of stages/registry.h
void register_stage_commands(CLI::App& app, GlobalOptions& global);
void register_analyze_command(CLI::App& app, GlobalOptions& global);    // analyze
void register_convert_command(CLI::App& app, GlobalOptions& global);    // convert
void register_splits_command(CLI::App& app, GlobalOptions& global);     // splits
void register_plot_command(CLI::App& app, GlobalOptions& global);       // plot

}  // namespace limoe::tools

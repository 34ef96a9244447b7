// `limoe_train info`: versions, BLAS and thread facts (the same as --version, as a subcommand).
// `limoe_train config FILE`: a config as the stages read it (bases resolved, --set applied).
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "limoe/config/config.h"
#include "limoe/io/runtime.h"
#include "tools/commands.h"

namespace limoe::tools {

namespace {

struct ConfigArgs {
  std::string file;
  std::vector<std::string> overrides;
};

}  // namespace

void register_info_commands(CLI::App& app, GlobalOptions& global) {
  CLI::App* info = app.add_subcommand("info", "Print versions, the BLAS in use and thread counts");
  info->callback([&global] { global.action = [] { std::cout << limoe::io::runtime_summary(); }; });

  auto args = std::make_shared<ConfigArgs>();
  CLI::App* config = app.add_subcommand(
      "config", "Print a config as the stages read it: every _base_ (nested ones too) resolved, the --set overrides applied");
  config->add_option("file", args->file, "JSON config (see configs/ and docs/config.md)")->required();
  config->add_option("--set", args->overrides, "Override a config value: --set key.path=value (repeatable, JSON values)");
  config->callback([args, &global] {
    global.action = [args] { std::cout << config::resolve_config(args->file, args->overrides).dump(2) << "\n"; };
  });
}

}  // namespace limoe::tools

// `limoe_train info`: versions, BLAS and thread facts (the same as --version, as a subcommand).
#include <iostream>

#include "limoe/io/runtime.h"
#include "tools/commands.h"

namespace limoe::tools {

void register_info_commands(CLI::App& app, GlobalOptions& global) {
  CLI::App* info = app.add_subcommand("info", "Print versions, the BLAS in use and thread counts");
  info->callback([&global] { global.action = [] { std::cout << limoe::io::runtime_summary(); }; });
}

}  // namespace limoe::tools

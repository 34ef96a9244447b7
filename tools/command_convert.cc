// `limoe_train convert`: upstream PyTorch checkpoints in (--from) and out (--to)
// (stages/convert/convert.h, docs/interop.md).
#include <iostream>
#include <memory>
#include <stdexcept>

#include "stages/convert/convert.h"
#include "stages/convert/upstream_format.h"
#include "tools/commands.h"

namespace limoe::tools {

void register_convert_command(CLI::App& app, GlobalOptions& global) {
  struct Args {
    std::string from, to;
    stages::convert::ConvertOptions options;
  };
  auto args = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "convert",
      "Import an upstream PyTorch checkpoint (--from FORMAT: .pth -> .ckpt for eval, infer, export, init_from) "
      "or write ours back for PyTorch users (--to FORMAT: .ckpt -> .pth). Formats: " +
          stages::convert::format_names());
  c->add_option("--from", args->from, "Format of the input .pth (" + stages::convert::format_names() + ")");
  c->add_option("--to", args->to, "Format of the output .pth (" + stages::convert::format_names() + ")");
  c->add_option("--input,-i", args->options.input, "Input file (.pth for --from; .ckpt or work folder for --to)")
      ->required();
  c->add_option("--out,-o", args->options.output, "Output file (written atomically)")->required();
  c->add_option("--dataset", args->options.dataset,
                "semantickitti | nuscenes (default: told by the upstream head's rows)");
  c->add_flag("--force", args->options.force, "Replace an existing output file (never the input)");
  c->callback([args, &global] {
    global.action = [args] {
      if (args->from.empty() == args->to.empty())
        throw std::invalid_argument("convert: give exactly one of --from FORMAT (import) or --to FORMAT (export)");
      stages::convert::ConvertOptions o = args->options;
      o.format = args->from.empty() ? args->to : args->from;
      stages::convert::find_format(o.format);  // unknown names fail before any file is read
      const nlohmann::json r = args->from.empty() ? stages::convert::export_checkpoint(o)
                                                  : stages::convert::import_checkpoint(o);
      if (!args->from.empty())
        std::cout << "imported " << r["format"].get<std::string>() << " (" << r["dataset"].get<std::string>()
                  << ", " << r["tensors"].get<size_t>() << " tensors) from " << o.input << " to " << o.output << "\n";
      else
        std::cout << "wrote " << r["tensors"].get<size_t>() << " tensors as " << r["format"].get<std::string>()
                  << " to " << o.output << "\n";
      std::cout << r.dump() << "\n";
    };
  });
}

}  // namespace limoe::tools

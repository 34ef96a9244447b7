// `limoe_train export`: a probe / finetune / sms checkpoint -> a TorchScript file whose
// forward(points [N, 4] float32) gives [N, C] logits (stages/export/export_model.h).
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>

#include "stages/eval/precision.h"
#include "stages/export/export_model.h"
#include "stages/export/export_tta.h"
#include "tools/commands.h"
#include "tools/eval_options.h"
#include "tools/output_checks.h"

namespace limoe::tools {

void register_export_command(CLI::App& app, GlobalOptions& global) {
  struct Args {
    std::string checkpoint;
    std::string out;
    bool force = false;
    int64_t tta = 1;
    std::string precision = "fp32";
  };
  auto args = std::make_shared<Args>();
  CLI::App* e = app.add_subcommand(
      "export",
      "Export a probe / finetune / sms checkpoint as TorchScript: forward(points [N, 4] float32) -> logits "
      "[N, C]; load it with torch::jit::load (C++) or torch.jit.load (Python) after loading liblimoe_ops");
  e->add_option("--checkpoint", args->checkpoint, "Checkpoint file or work folder (its checkpoints/last.ckpt)")
      ->required();
  e->add_option("--out", args->out, "Output TorchScript file (written atomically; never an input or a checkpoint)")
      ->required();
  e->add_flag("--force", args->force, "Replace an existing --out file (never a checkpoint)");
  add_tta_option(e, args->tta);
  e->add_option("--precision", args->precision, stages::kPrecisionHelp)->capture_default_str()->check(CLI::IsMember({"fp32", "bf16"}));
  e->callback([args, &global] {
    global.action = [args] {
      if (!std::filesystem::exists(args->checkpoint))
        throw std::runtime_error(args->checkpoint + ": no such checkpoint file or folder");
      check_output_file("--out", args->out, {{"--checkpoint", checkpoint_file_of(args->checkpoint)}}, args->force);
      const auto t0 = std::chrono::steady_clock::now();
      const nlohmann::json meta = stages::export_model(args->checkpoint, args->out, args->precision);
      stages::bake_tta_into_export(args->out, args->tta);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::string nets;
      for (const auto& n : meta["nets"]) nets += (nets.empty() ? "" : " + ") + n["type"].get<std::string>();
      std::cout << "exported " << meta["stage"].get<std::string>() << " model (" << nets << ", "
                << meta["num_classes"].get<int64_t>() << " classes, " << meta["precision"].get<std::string>() << ") from "
                << meta["source"].get<std::string>()
                << (args->tta > 1 ? ", TTA " + std::to_string(args->tta) + " views baked in" : "") << " to " << args->out
                << " in " << s << " s\n";
    };
  });
}

}  // namespace limoe::tools

// `limoe_train probe` (linear probing: frozen backbone in eval mode, a linear head trains) and
// `finetune` (single view, everything trains), both evaluated on data.val (mIoU).
#include <filesystem>
#include <iostream>

#include "limoe/config/config.h"
#include "stages/probe/segmentation_task.h"
#include "tools/commands.h"
#include "tools/stage_cli.h"

namespace limoe::tools {
namespace {

void run_segmentation(StageRun& run, stages::SegmentationMode mode) {
  config::ConfigObject root(run.config, "", run.source);
  const stages::EngineConfig engine = stages::EngineConfig::read(root);
  stages::SegmentationConfig cfg = stages::SegmentationConfig::read(root, mode);
  root.finish();
  stages::SegmentationTask task(cfg);
  stages::Trainer trainer(task, engine, run.options);
  auto eval = std::make_shared<stages::SegmentationEvalHook>(task);
  trainer.add_hook(eval);
  trainer.log(stages::to_string(mode) + ": " + std::to_string(task.dataset_size()) + " labelled scans, " +
              std::to_string(task.num_classes()) + " classes, backbone " +
              (engine.init_from ? "from " + engine.init_from->path : std::string("randomly initialised")));
  trainer.train();
  if (trainer.is_lead() && !eval->last().is_null())
    std::cout << eval->last().dump() << "\n";
  else if (trainer.is_lead())
    trainer.log("no data.val: nothing evaluated");
}

}  // namespace

void register_probe_commands(CLI::App& app, GlobalOptions& global) {
  auto probe = std::make_shared<StageCliArgs>();
  CLI::App* p = app.add_subcommand("probe", "Linear probing: frozen backbone (eval mode), only a linear head "
                                            "trains; mIoU on data.val");
  add_stage_options(p, *probe);
  p->callback([probe, &global] {
    global.action = [probe, &global] {
      run_stage_command("probe", *probe, global,
                        [](StageRun& r) { run_segmentation(r, stages::SegmentationMode::kLinearProbe); });
    };
  });

  auto ft = std::make_shared<StageCliArgs>();
  CLI::App* f = app.add_subcommand("finetune", "Single-view fine-tuning (no MoE) of a backbone with a linear "
                                               "head; mIoU on data.val");
  add_stage_options(f, *ft);
  f->callback([ft, &global] {
    global.action = [ft, &global] {
      run_stage_command("finetune", *ft, global,
                        [](StageRun& r) { run_segmentation(r, stages::SegmentationMode::kFinetune); });
    };
  });
}

}  // namespace limoe::tools

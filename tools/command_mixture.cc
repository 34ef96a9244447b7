// `limoe_train cml` (stage 2, contrastive mixture learning), `sms` (stage 3, semantic mixture
// supervision) and `analyze` (expert loadings of a finished CML / SMS run).
#include <filesystem>
#include <iostream>
#include <memory>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "stages/analysis/analyze.h"
#include "stages/cml/cml_task.h"
#include "stages/sms/sms_task.h"
#include "tools/commands.h"
#include "tools/stage_cli.h"

namespace limoe::tools {
namespace fs = std::filesystem;

namespace {

// Logs what every part loaded (the task builds the model inside train()).
class BuildLogHook : public stages::Hook {
 public:
  explicit BuildLogHook(std::function<std::vector<std::string>()> lines) : lines_(std::move(lines)) {}
  void before_train(stages::Trainer& t) override {
    for (const auto& l : lines_()) t.log(l);
  }

 private:
  std::function<std::vector<std::string>()> lines_;
};

void run_cml(StageRun& run) {
  config::ConfigObject root(run.config, "", run.source);
  const stages::EngineConfig engine = stages::EngineConfig::read(root);
  stages::CmlConfig cfg = stages::CmlConfig::read(root);
  root.finish();
  stages::CmlTask task(cfg);
  stages::Trainer trainer(task, engine, run.options);
  trainer.add_hook(std::make_shared<BuildLogHook>([&task] { return task.build_log(); }));
  trainer.add_hook(std::make_shared<stages::CmlLoadingHook>(task));
  std::string experts;
  for (const auto& n : cfg.expert_names()) experts += (experts.empty() ? "" : " + ") + n;
  trainer.log("cml: " + std::to_string(task.dataset_size()) + " scans from " + cfg.train_data.spec.root + "; experts " +
              experts + " (" + stages::to_string(cfg.moe.strategy()) + "), student " + cfg.student.name);
  trainer.train();
  trainer.log("done: " + trainer.checkpoint_dir() + "/last.ckpt (later stages load \"student.backbone.\")");
}

void run_sms(StageRun& run) {
  config::ConfigObject root(run.config, "", run.source);
  const stages::EngineConfig engine = stages::EngineConfig::read(root);
  stages::SmsConfig cfg = stages::SmsConfig::read(root);
  root.finish();
  stages::SmsTask task(cfg);
  stages::Trainer trainer(task, engine, run.options);
  trainer.add_hook(std::make_shared<BuildLogHook>([&task] { return task.build_log(); }));
  auto eval = std::make_shared<stages::SmsEvalHook>(task);
  trainer.add_hook(eval);
  std::string nets;
  for (const auto& n : cfg.net_names()) nets += (nets.empty() ? "" : " + ") + n;
  trainer.log("sms: " + std::to_string(task.dataset_size()) + " labelled scans, " + std::to_string(task.num_classes()) +
              " classes; nets " + nets + " (" + stages::to_string(cfg.moe.strategy()) + ")");
  trainer.train();
  if (trainer.is_lead() && !eval->last().is_null())
    std::cout << eval->last().dump() << "\n";
  else if (trainer.is_lead())
    trainer.log("no data.val: nothing evaluated");
}

struct AnalyzeArgs {
  std::string run_dir;
  std::string config;
  std::vector<std::string> overrides;
  std::string checkpoint;
  std::string out;
  std::string split;
  int64_t max_scans = 0;
};

void run_analyze(const AnalyzeArgs& a) {
  stages::analysis::AnalyzeOptions o;
  std::string config_path = a.config;
  if (config_path.empty()) {
    if (a.run_dir.empty()) throw std::runtime_error("analyze: give --run <work dir> or --config and --checkpoint");
    config_path = (fs::path(a.run_dir) / "config.json").string();
    if (!fs::exists(config_path)) throw std::runtime_error(config_path + ": not found (is " + a.run_dir + " a cml/sms work dir?)");
  }
  o.config = config::resolve_config(config_path, a.overrides);
  o.source = config_path;
  o.checkpoint = a.checkpoint;
  if (o.checkpoint.empty()) {
    if (a.run_dir.empty()) throw std::runtime_error("analyze: --checkpoint is required without --run");
    o.checkpoint = (fs::path(a.run_dir) / "checkpoints" / "last.ckpt").string();
  }
  if (!fs::exists(o.checkpoint)) throw std::runtime_error(o.checkpoint + ": checkpoint not found");
  o.out_dir = !a.out.empty() ? a.out : !a.run_dir.empty() ? (fs::path(a.run_dir) / "loadings").string() : "loadings";
  o.max_scans = a.max_scans;
  o.split = a.split;
  const auto r = stages::analysis::analyze_run(o);
  for (const auto& f : r.files) std::cerr << "[analyze] wrote " << f << "\n";
  std::cout << r.summary.dump() << "\n";
}

}  // namespace

void register_mixture_commands(CLI::App& app, GlobalOptions& global) {
  auto cml = std::make_shared<StageCliArgs>();
  CLI::App* c = app.add_subcommand("cml", "Stage 2: contrastive mixture learning (frozen stage-1 experts mixed by "
                                          "the MoE layer, distilled into one student net)");
  add_stage_options(c, *cml);
  c->callback([cml, &global] {
    global.action = [cml, &global] { run_stage_command("cml", *cml, global, run_cml); };
  });

  auto sms = std::make_shared<StageCliArgs>();
  CLI::App* s = app.add_subcommand("sms", "Stage 3: semantic mixture supervision (range/voxel/point nets with "
                                          "class heads, logits mixed by the MoE layer); mIoU on data.val");
  add_stage_options(s, *sms);
  s->callback([sms, &global] {
    global.action = [sms, &global] { run_stage_command("sms", *sms, global, run_sms); };
  });

  auto an = std::make_shared<AnalyzeArgs>();
  CLI::App* a = app.add_subcommand("analyze", "Expert loadings of a CML run (gates by beam and by distance) or an "
                                              "SMS run (gates by class), as CSV and PNG charts");
  a->add_option("--run,-r", an->run_dir, "Work dir of a cml/sms run (its config.json and checkpoints/last.ckpt)");
  a->add_option("--config,-c", an->config, "Config instead of <run>/config.json");
  a->add_option("--set", an->overrides, "Override a config value: --set key.path=value (repeatable)")->take_all();
  a->add_option("--checkpoint", an->checkpoint, "Checkpoint instead of <run>/checkpoints/last.ckpt");
  a->add_option("--out,-o", an->out, "Output folder (default <run>/loadings)");
  a->add_option("--split", an->split, "Dataset to measure on: train (CML default) or val (SMS default)");
  a->add_option("--max-scans", an->max_scans, "Use only the first N scans (0 = all)")->capture_default_str()->check(CLI::NonNegativeNumber);
  a->callback([an, &global] { global.action = [an] { run_analyze(*an); }; });
}

}  // namespace limoe::tools

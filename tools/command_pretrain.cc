// `limoe_train pretrain` (stage 1, image-to-LiDAR) and `pretrain-2d` (the built-in image encoder
// trained on the synthetic world's masks), plus the option plumbing every training command shares.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/runtime.h"
#include "stages/engine/distributed.h"
#include "stages/engine/launcher.h"
#include "stages/pretrain/pretrain_task.h"
#include "stages/pretrain_2d/pretrain_2d_task.h"
#include "tools/commands.h"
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

void run_pretrain(StageRun& run) {
  config::ConfigObject root(run.config, "", run.source);
  const stages::EngineConfig engine = stages::EngineConfig::read(root);
  stages::PretrainConfig cfg = stages::PretrainConfig::read(root);
  root.finish();
  stages::PretrainTask task(cfg);
  stages::Trainer trainer(task, engine, run.options);
  if (cfg.image_encoder.value("type", "") == "small_cnn" && !engine.init_from)
    trainer.log("warning: the small_cnn teacher has no init_from (random weights); train it with "
                "`limoe_train pretrain-2d` and load it with init_from (docs/stage1.md)");
  trainer.log("stage 1: " + std::to_string(task.dataset_size()) + " scans from " + cfg.train_data.spec.root + ", " +
              std::to_string(trainer.config().train.batch_size) + " per rank");
  trainer.train();
  const auto& c = task.superpixel_cache();
  trainer.log("superpixel cache: " + std::to_string(c.misses()) + " SLIC runs, " + std::to_string(c.hits()) +
              " memory hits, " + std::to_string(c.disk_hits()) + " disk hits");
  trainer.log("done: " + trainer.checkpoint_dir() + "/last.ckpt (load \"backbone.\" into later stages)");
}

void run_pretrain_2d(StageRun& run) {
  config::ConfigObject root(run.config, "", run.source);
  const stages::EngineConfig engine = stages::EngineConfig::read(root);
  stages::Pretrain2dConfig cfg = stages::Pretrain2dConfig::read(root);
  root.finish();
  stages::Pretrain2dTask task(cfg);
  stages::Trainer trainer(task, engine, run.options);
  trainer.train();
  if (cfg.val_data && trainer.is_lead()) {
    stages::DataSource val(*cfg.val_data);
    auto* model = dynamic_cast<stages::Pretrain2dModelImpl*>(&trainer.model());
    const metrics::ConfusionMatrix cm = task.evaluate(*model, val);
    nlohmann::json j;
    j["pixel_miou"] = 100.0 * cm.miou();
    j["pixel_accuracy"] = 100.0 * cm.accuracy();
    j["scans"] = val.size();
    io::write_text_atomically((fs::path(run.options.work_dir) / "eval.json").string(), j.dump(2) + "\n");
    std::ostringstream msg;
    msg << "pixel mIoU on " << val.size() << " val scans: " << j["pixel_miou"].get<double>() << " (accuracy "
        << j["pixel_accuracy"].get<double>() << ")";
    trainer.log(msg.str());
  }
  trainer.log("done: " + trainer.checkpoint_dir() + "/last.ckpt (stage 1 loads \"image_encoder.\" from it)");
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
  run.options.resume = a.resume;
  run.options.resolved_config = run.config;
  run.options.progress = !a.quiet;
  if (a.world_size > 1) run.options.distributed = stages::init_distributed(a.world_size, a.rank, a.master_addr, a.master_port);
  body(run);
}

void register_pretrain_commands(CLI::App& app, GlobalOptions& global) {
  auto pre = std::make_shared<StageCliArgs>();
  CLI::App* p = app.add_subcommand("pretrain", "Stage 1: image-to-LiDAR contrastive pretraining of a 3D net "
                                               "(SLIC superpixels, frozen image encoder)");
  add_stage_options(p, *pre);
  p->callback([pre, &global] {
    global.action = [pre, &global] { run_stage_command("pretrain", *pre, global, run_pretrain); };
  });

  auto p2 = std::make_shared<StageCliArgs>();
  CLI::App* q = app.add_subcommand("pretrain-2d", "Train the built-in image encoder on the synthetic world's class "
                                                  "masks (the stand-in for ImageNet/DINOv2 weights)");
  add_stage_options(q, *p2);
  q->callback([p2, &global] {
    global.action = [p2, &global] { run_stage_command("pretrain-2d", *p2, global, run_pretrain_2d); };
  });
}

}  // namespace limoe::tools

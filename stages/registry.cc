// One function per stage: config -> task -> trainer (+ the stage's hooks and log lines) -> train.
#include "stages/registry.h"

#include <filesystem>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "stages/cml/cml_task.h"
#include "stages/engine/best_checkpoint.h"
#include "stages/pretrain/pretrain_task.h"
#include "stages/pretrain/superflow_batch.h"
#include "stages/pretrain_2d/pretrain_2d_task.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"

namespace limoe::stages {
namespace {
namespace fs = std::filesystem;

// Logs what every part of a mixture loaded (the task builds the model inside train()).
class BuildLogHook : public Hook {
 public:
  explicit BuildLogHook(const std::vector<std::string>& lines) : lines_(lines) {}
  void before_train(Trainer& t) override {
    for (const auto& l : lines_) t.log(l);
  }

 private:
  const std::vector<std::string>& lines_;
};

// Every stage reads the engine's section and its own strictly (a key left over is an error naming it).
template <class Config>
struct StageConfig {
  EngineConfig engine;
  Config stage;
};

template <class Config, class Read>
StageConfig<Config> read_stage_config(const nlohmann::json& config, const std::string& source, Read read) {
  config::ConfigObject root(config, "", source);
  EngineConfig engine = EngineConfig::read(root);
  Config stage = read(root);
  root.finish();
  return {std::move(engine), std::move(stage)};
}

// The validation hook and the best-checkpoint hook that keeps the best record it produced.
template <class EvalHook, class Task>
std::shared_ptr<EvalHook> add_eval_hooks(Trainer& trainer, Task& task) {
  auto eval = std::make_shared<EvalHook>(task);
  trainer.add_hook(eval);
  trainer.add_hook(std::make_shared<BestCheckpointHook>([eval] { return eval->last(); }));
  return eval;
}

// Trains, then returns the last validation record (null, said in the log, when there was no data.val).
template <class EvalHook>
nlohmann::json train_and_report(Trainer& trainer, const EvalHook& eval) {
  trainer.train();
  if (trainer.is_lead() && eval.last().is_null()) trainer.log("no data.val: nothing evaluated");
  return eval.last();
}

std::string joined_with_plus(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : " + ") + n;
  return s;
}

nlohmann::json run_pretrain(const nlohmann::json& config, const std::string& source, const RunOptions& options) {
  const auto [engine, cfg] = read_stage_config<PretrainConfig>(config, source, &PretrainConfig::read);
  PretrainTask task(cfg);
  Trainer trainer(task, engine, options);
  if (cfg.image_encoder.value("type", "") == "small_cnn" && !engine.init_from)
    trainer.log("warning: the small_cnn teacher has no init_from (random weights); train it with "
                "`limoe_train pretrain-2d` and load it with init_from (docs/stage1.md)");
  trainer.log("stage 1: " + std::to_string(task.dataset_size()) + " scans from " + cfg.train_data.spec.root + ", " +
              std::to_string(trainer.config().train.batch_size) + " per rank");
  if (cfg.paradigm == Paradigm::kSuperflow)
    for (const auto& line : superflow_data_report(task.data(), cfg.superflow)) trainer.log(line);
  trainer.train();
  const auto& c = task.superpixel_cache();
  trainer.log("superpixel cache: " + std::to_string(c.misses()) + " SLIC runs, " + std::to_string(c.hits()) +
              " memory hits, " + std::to_string(c.disk_hits()) + " disk hits");
  trainer.log("done: " + trainer.checkpoint_dir() + "/last.ckpt (load \"backbone.\" into later stages)");
  return nullptr;
}

nlohmann::json run_pretrain_2d(const nlohmann::json& config, const std::string& source, const RunOptions& options) {
  const auto [engine, cfg] = read_stage_config<Pretrain2dConfig>(config, source, &Pretrain2dConfig::read);
  Pretrain2dTask task(cfg);
  Trainer trainer(task, engine, options);
  trainer.train();
  nlohmann::json j = nullptr;
  if (cfg.val_data && trainer.is_lead()) {
    DataSource val(*cfg.val_data);
    auto* model = dynamic_cast<Pretrain2dModelImpl*>(&trainer.model());
    const metrics::ConfusionMatrix cm = task.evaluate(*model, val);
    j = nlohmann::json::object();
    j["pixel_miou"] = 100.0 * cm.miou();
    j["pixel_accuracy"] = 100.0 * cm.accuracy();
    j["scans"] = val.size();
    io::write_text_atomically((fs::path(options.work_dir) / "eval.json").string(), j.dump(2) + "\n");
    std::ostringstream msg;
    msg << "pixel mIoU on " << val.size() << " val scans: " << j["pixel_miou"].get<double>() << " (accuracy "
        << j["pixel_accuracy"].get<double>() << ")";
    trainer.log(msg.str());
  }
  trainer.log("done: " + trainer.checkpoint_dir() + "/last.ckpt (stage 1 loads \"image_encoder.\" from it)");
  return j;
}

nlohmann::json run_segmentation(const nlohmann::json& config, const std::string& source, const RunOptions& options,
                                SegmentationMode mode) {
  const auto read_for_mode = [mode](config::ConfigObject& root) { return SegmentationConfig::read(root, mode); };
  const auto [engine, cfg] = read_stage_config<SegmentationConfig>(config, source, read_for_mode);
  SegmentationTask task(cfg);
  Trainer trainer(task, engine, options);
  const auto eval = add_eval_hooks<SegmentationEvalHook>(trainer, task);
  trainer.log(to_string(mode) + ": " + std::to_string(task.dataset_size()) + " labelled scans, " +
              std::to_string(task.num_classes()) + " classes, backbone " +
              (engine.init_from ? "from " + engine.init_from->path : std::string("randomly initialised")));
  return train_and_report(trainer, *eval);
}

nlohmann::json run_probe(const nlohmann::json& config, const std::string& source, const RunOptions& options) {
  return run_segmentation(config, source, options, SegmentationMode::kLinearProbe);
}

nlohmann::json run_finetune(const nlohmann::json& config, const std::string& source, const RunOptions& options) {
  return run_segmentation(config, source, options, SegmentationMode::kFinetune);
}

nlohmann::json run_cml(const nlohmann::json& config, const std::string& source, const RunOptions& options) {
  const auto [engine, cfg] = read_stage_config<CmlConfig>(config, source, &CmlConfig::read);
  CmlTask task(cfg);
  Trainer trainer(task, engine, options);
  trainer.add_hook(std::make_shared<BuildLogHook>(task.build_log()));
  trainer.add_hook(std::make_shared<CmlLoadingHook>(task));
  trainer.log("cml: " + std::to_string(task.dataset_size()) + " scans from " + cfg.train_data.spec.root + "; experts " +
              joined_with_plus(cfg.expert_names()) + " (" + to_string(cfg.moe.strategy()) + "), student " +
              cfg.student.name);
  trainer.train();
  trainer.log("done: " + trainer.checkpoint_dir() + "/last.ckpt (later stages load \"student.backbone.\")");
  return nullptr;
}

nlohmann::json run_sms(const nlohmann::json& config, const std::string& source, const RunOptions& options) {
  const auto [engine, cfg] = read_stage_config<SmsConfig>(config, source, &SmsConfig::read);
  SmsTask task(cfg);
  Trainer trainer(task, engine, options);
  trainer.add_hook(std::make_shared<BuildLogHook>(task.build_log()));
  const auto eval = add_eval_hooks<SmsEvalHook>(trainer, task);
  trainer.log("sms: " + std::to_string(task.dataset_size()) + " labelled scans, " + std::to_string(task.num_classes()) +
              " classes; nets " + joined_with_plus(cfg.net_names()) + " (" + to_string(cfg.moe.strategy()) + ")");
  return train_and_report(trainer, *eval);
}

}  // namespace

const std::vector<StageDefinition>& registered_stages() {
  static const std::vector<StageDefinition> stages{
      {"pretrain-2d", "Train the built-in small image encoder on the synthetic world's class masks (stage 1's teacher)",
       &run_pretrain_2d},
      {"pretrain", "Stage 1: image-to-LiDAR pretraining (SLidR paradigm) of one LiDAR net", &run_pretrain},
      {"probe", "Linear probing: frozen backbone (eval mode), only a linear head trains; mIoU on data.val", &run_probe},
      {"finetune", "Single-view fine-tuning (no MoE) of a backbone with a linear head; mIoU on data.val",
       &run_finetune},
      {"cml", "Stage 2: contrastive mixture learning (frozen stage-1 experts mixed by the MoE layer, distilled into "
              "one student net)",
       &run_cml},
      {"sms", "Stage 3: semantic mixture supervision (range/voxel/point nets with class heads, logits mixed by the "
              "MoE layer); mIoU on data.val",
       &run_sms},
  };
  return stages;
}

const StageDefinition& find_stage(const std::string& name) {
  std::string known;
  for (const auto& s : registered_stages()) {
    if (s.name == name) return s;
    known += (known.empty() ? "" : ", ") + s.name;
  }
  throw std::invalid_argument("unknown stage \"" + name + "\" (known: " + known + ")");
}

nlohmann::json run_stage(const std::string& name, const nlohmann::json& config, const std::string& source,
                         RunOptions options) {
  const StageDefinition& s = find_stage(name);
  options.stage = name;
  return s.run(config, source, options);
}

}  // namespace limoe::stages

// best.ckpt by validation mIoU: the decision, its broadcast across ranks and the files.
#include "stages/engine/best_checkpoint.h"

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "limoe/io/atomic_file.h"
#include "stages/engine/checkpoint_files.h"
#include "stages/engine/distributed.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {
namespace fs = std::filesystem;

BestCheckpointHook::BestCheckpointHook(std::function<nlohmann::json()> last_eval) : last_eval_(std::move(last_eval)) {}

void BestCheckpointHook::before_train(Trainer& t) {
  // A resumed run must not replace a better best.ckpt of its first part by a worse score.
  const fs::path json = fs::path(t.checkpoint_dir()) / "best.json";
  if (t.start_step() == 0 || !fs::exists(json)) return;
  try {
    const nlohmann::json j = nlohmann::json::parse(io::read_file(json.string()));
    best_miou_ = j.at("miou").get<double>();
    best_step_ = j.at("step").get<int64_t>();
  } catch (const std::exception& e) {
    throw std::runtime_error(json.string() + ": unreadable record of the best checkpoint (" + e.what() +
                             "); delete it to start the best-mIoU record afresh");
  }
}

void BestCheckpointHook::consider(Trainer& t) {
  if (!t.options().checkpoints || offered_step_ == t.step()) return;
  double miou = std::nan("");
  if (t.is_lead() && last_eval_) {
    const nlohmann::json e = last_eval_();
    if (e.is_object() && e.value("step", int64_t{-1}) == t.step() && e.contains("miou") && e["miou"].is_number())
      miou = e["miou"].get<double>();
  }
  if (t.distributed().active()) {
    // Only the lead evaluates; the others need its score to join a collective save.
    auto v = torch::full({1}, miou, torch::kFloat64);
    t.distributed().broadcast(v, 0);
    miou = v.item<double>();
  }
  offer(t, miou);
}

bool BestCheckpointHook::offer(Trainer& t, double miou) {
  // A step without a score yet (after_epoch runs before the end-of-training eval) stays open, so
  // after_train can still offer it once the eval hook has scored it.
  if (std::isnan(miou)) return false;
  offered_step_ = t.step();
  if (!(miou > best_miou_)) return false;
  const fs::path dir = t.checkpoint_dir();
  const fs::path step_file = dir / checkpoint_step_file_name(t.step());
  const fs::path best = dir / "best.ckpt";
  if (fs::exists(step_file)) {
    if (t.is_lead()) publish_checkpoint_file(step_file, best);
  } else {
    t.save_checkpoint(best.string());  // collective; atomic on the lead
  }
  best_miou_ = miou;
  best_step_ = t.step();
  if (t.is_lead())
    io::write_text_atomically((dir / "best.json").string(),
                              nlohmann::json({{"step", best_step_}, {"miou", best_miou_}, {"metric", "val mIoU"},
                                              {"file", "best.ckpt"}})
                                      .dump(2) +
                                  "\n");
  return true;
}

}  // namespace limoe::stages

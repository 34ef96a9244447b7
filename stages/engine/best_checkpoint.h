// save_best by validation mIoU: <work_dir>/checkpoints/best.ckpt (a plain file, like last.ckpt)
// holds the step whose evaluation had the highest mIoU, and best.json says which step and score.
// Not for: running the evaluation (the stages' eval hooks do) or periodic checkpoints (hooks.h).
#pragma once

#include <nlohmann/json.hpp>

#include <functional>
#include <limits>

#include "stages/engine/hooks.h"

namespace limoe::stages {

// Add it after the stage's eval hook. After every epoch and at the end it asks `last_eval` for
// the newest evaluation record ({"step", "miou", ...}, null when none; lead rank) and, when that
// record is of the current step and beats every earlier one (strictly: ties keep the earlier
// step), publishes best.ckpt: a hard link (else a copy) of this step's step file when the
// checkpoint hook already wrote it, otherwise a checkpoint saved for the purpose. All ranks take
// the same decision (the lead's score is broadcast). Resumed runs continue from best.json.
// Nothing is written when the run writes no checkpoints (RunOptions::checkpoints).
class BestCheckpointHook : public Hook {
 public:
  explicit BestCheckpointHook(std::function<nlohmann::json()> last_eval);
  void before_train(Trainer& t) override;
  void after_epoch(Trainer& t) override { consider(t); }
  void after_train(Trainer& t) override { consider(t); }

  // The decision itself, on every rank with the same `miou` (percent; NaN = no evaluation now).
  // Returns true when best.ckpt was replaced.
  bool offer(Trainer& t, double miou);
  double best_miou() const { return best_miou_; }
  int64_t best_step() const { return best_step_; }

 private:
  void consider(Trainer& t);
  std::function<nlohmann::json()> last_eval_;
  double best_miou_ = -std::numeric_limits<double>::infinity();
  int64_t best_step_ = -1;
  int64_t offered_step_ = -1;
};

}  // namespace limoe::stages

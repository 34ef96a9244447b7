// The evaluation runner: a loaded segmentor over a dataset split (mIoU, per-class IoU, accuracy,
// confusion matrix, JSON and a terminal table), and the Robo3D robustness run over the corrupted
// copies `limoe_train corrupt` wrote (CE, RR, mCE, mRR). Not for: loading models (segmentor.h),
// the metric formulas (limoe/metrics) or writing predictions (predict.h).
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "limoe/data/dataset.h"
#include "limoe/metrics/confusion.h"
#include "limoe/metrics/robustness.h"
#include "stages/eval/segmentor.h"

namespace limoe::stages {

// Which scans of a dataset: "all", a split file (limoe/data/splits.h; anything with '/' or
// ending in ".txt"), or for the SemanticKITTI layout the official sequences ("train" 00-07, 09,
// 10; "val" 08; "test" 11-21; only those present are used). nuScenes has no built-in scene lists:
// use "all" on the version folder you want, or a split file of sample tokens.
struct EvalData {
  data::DatasetSpec spec;  // cameras default to none and images are never read
  std::string split = "all";
  int64_t max_scans = 0;   // the first n after the split (0 = all)
  int64_t tta = 1;         // test-time augmentation views (stages/eval/tta.h; 1 = none)
  // Earlier sweeps merged into each scan (limoe/data/multi_sweep_scan.h; the metric counts the key
  // frame's points only); -1 = what the checkpoint trained with (trained_sweeps).
  int64_t sweeps = -1;
};

struct EvalProgress {
  int64_t done = 0, total = 0;
  std::string id;
};

struct EvalResult {
  metrics::ConfusionMatrix confusion{1};
  std::vector<std::string> class_names;
  // sms checkpoints: each net's own predictions (its point logits' argmax), in gate order.
  std::vector<std::pair<std::string, metrics::ConfusionMatrix>> nets;
  std::string dataset;     // root
  std::string split;
  int64_t tta = 1;         // views voted per scan
  int64_t scans = 0;
  double seconds = 0;      // wall time of read + forward + counting
  double forward_seconds = 0;

  // {"miou", "accuracy" (percent of all points), "macc" (mean per-class accuracy), "iou": {class:
  //  percent | null}, "acc": {class: percent | null (no ground truth)}, "classes": [...],
  //  "per_class": [{"class", "iou", "acc", "tp", "fp", "fn", "points"}], "confusion": [[...]] (rows =
  //  ground truth, columns = prediction), "tta" (views), "tta_views" (their names), "scans", "points", "seconds", "scans_per_second"}; sms
  //  also "nets": {name: {"miou", "accuracy", "iou"}}.
  nlohmann::json to_json() const;
};

// Evaluates one scan at a time (results do not depend on batching). Throws naming the dataset
// and the checkpoint when their class counts differ, and naming the scan file when a scan has no
// labels or its labels do not match its points.
EvalResult evaluate_segmentor(const LoadedSegmentor& model, const EvalData& data,
                              const std::function<void(const EvalProgress&)>& progress = {});

// The scans `data` selects, opened (shared by eval and infer).
struct SelectedScans {
  std::unique_ptr<data::Dataset> dataset;
  std::vector<size_t> rows;
};
SelectedScans select_scans(const EvalData& data);

// Terminal table: one row per class (IoU, accuracy, TP, FP, FN, ground-truth points), then mIoU,
// mAcc and accuracy; `confusion` appends the confusion matrix.
std::string format_eval_table(const EvalResult& result, bool confusion = false);

// One corrupted set of a robustness run.
struct RobustnessSet {
  std::string corruption, severity;
  std::string root;
  EvalResult result;
};

struct RobustnessRun {
  EvalResult clean;
  std::vector<RobustnessSet> sets;  // in the manifest's order
  metrics::RobustnessReport report;
  nlohmann::json to_json() const;   // {"clean": {...}, "sets": [...], "robustness": {...}}
};

// Reads <dir>/corruptions.json (written by `limoe_train corrupt`), evaluates every setting it
// lists that exists on disk plus the clean set (`clean`; its spec.root empty = the manifest's
// input_root with its sequences and label folder), and computes CE/RR against `baseline` (a path
// or name for find_robustness_baseline; "" = the MinkUNet-18 baseline of the manifest's
// benchmark). Throws naming the manifest when it is missing or lists no setting present.
RobustnessRun evaluate_robustness(const LoadedSegmentor& model, const std::string& dir, EvalData clean,
                                  const std::string& baseline,
                                  const std::function<void(const std::string& set, const EvalProgress&)>& progress = {});

}  // namespace limoe::stages

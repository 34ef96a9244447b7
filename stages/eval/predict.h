// `infer`'s work: predictions of a loaded segmentor for a folder of scans (or one scan file, or a
// dataset root) written as SemanticKITTI .label files, optional coloured PLY and BEV pictures of
// the predictions and, where ground truth exists, of the errors. Not for: metrics (evaluate.h).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "limoe/viz/bev.h"
#include "stages/eval/evaluate.h"
#include "stages/eval/segmentor.h"
#include "stages/eval/submission.h"

namespace limoe::stages {

struct InferOptions {
  // A scan file (*.bin: KITTI 4 x float32; *.pcd.bin: nuScenes 5 x float32), a folder of such
  // files, or a dataset root (sequences/ or v1.0-*/ inside; read through open_dataset).
  std::string input;
  std::string output;
  bool ply = false;
  bool bev = false;
  viz::BevOptions bev_options;
  // Label map of the raw ids written and of any ground truth read ("" = the checkpoint's).
  std::string label_map;
  std::string label_dir = "labels";   // dataset roots (KITTI layout)
  std::vector<std::string> sequences;  // dataset roots (KITTI layout); empty = all
  int64_t max_scans = 0;               // 0 = all
  std::string version;                 // dataset roots (nuScenes layout): table folder; "" = the only one
  int64_t tta = 1;                     // test-time augmentation views (tta.h; 1 = none)
  SubmissionOptions submission;        // benchmark layout (submission.h); format "" = the files below
  // Earlier sweeps merged into each scan of a dataset root (predictions: the key frame's points
  // only); -1 = what the checkpoint trained with. Scan files and folders have no sweeps: > 0 throws
  // naming the input.
  int64_t sweeps = -1;
};

struct InferredScan {
  std::string id;
  int64_t points = 0;
  bool has_labels = false;
  std::string label_file, ply_file, bev_file, error_file;  // "" when not written (label_file: the
                                                          // lidarseg .bin of a nuScenes submission)
};

struct InferSummary {
  std::vector<InferredScan> scans;
  int64_t points = 0;
  double seconds = 0;          // wall time, reading and writing included
  double forward_seconds = 0;  // the model alone
};

// Output names: scan files -> <out>/<stem>.label (+ .ply, _pred.png, _error.png); KITTI dataset
// roots -> <out>/sequences/SS/predictions/NNNNNN.* (the SemanticKITTI submission layout);
// nuScenes roots -> <out>/<lidar file name without .pcd.bin>.*. submission.format "semantickitti":
// KITTI roots only, the layout above; "nuscenes": nuScenes roots only, <out>/lidarseg/<split>/
// <lidar sample_data token>_lidarseg.bin (uint8 challenge ids, one per keyframe point) and
// <out>/<split>/submission.json, no .label / PLY / BEV. Ground truth is used for error
// maps only: beside a scan file as <stem>.label (same folder or ../labels/), in a dataset its
// labels. Throws naming the file on unreadable / truncated scans, label count mismatches, and
// when no label map is known for writing raw ids.
InferSummary run_inference(const LoadedSegmentor& model, const InferOptions& options,
                           const std::function<void(const EvalProgress&)>& progress = {});

}  // namespace limoe::stages

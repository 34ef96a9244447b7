// A trained segmentor loaded back from any checkpoint the segmentation stages write (probe /
// finetune: SegmentationModel; sms: the SMS nets + MoE), with one `logits` call for all of them.
// Not for: stage-1 / CML checkpoints (they give features, not classes), training or metrics.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "backbones/backbone.h"
#include "limoe/data/label_map.h"
#include "stages/common/dataset_config.h"

namespace limoe::stages {

struct LoadedSegmentor {
  std::string stage;                         // "probe" | "finetune" | "sms" | "convert"
  std::string path;                          // the checkpoint file read
  nlohmann::json config;                     // the resolved config stored with the checkpoint
  std::shared_ptr<torch::nn::Module> model;  // SegmentationModelImpl or SmsModelImpl, eval mode
  int64_t num_classes = 0;
  // Rows of the classifier when it has more than num_classes (an imported upstream head that
  // counts the ignore class); 0 otherwise. logits() returns the first num_classes columns.
  int64_t head_rows = 0;
  std::vector<std::string> class_names;      // from the config's label map ("class_<i>" if unknown)
  // The training data's label map (raw ids <-> train ids); null when it could not be found (the
  // training data moved away and its config names no map).
  std::shared_ptr<const data::LabelMap> label_map;
  std::vector<std::string> net_names;        // sms: the nets in gate order; else {backbone type}
  int64_t step = 0;                          // optimizer steps of the checkpoint
  std::string precision = "fp32";            // "bf16" after with_precision (stages/eval/precision.h)
  // [P, C] float32 logits of a batch of scans (eval mode, no grad, MoE noise off).
  std::function<at::Tensor(const backbones::BackboneInput&)> logits;
  // sms only (empty otherwise): each net's own point logits in net_names order, then the fused
  // ones (the last equals logits()); one forward for all.
  std::function<std::vector<at::Tensor>(const backbones::BackboneInput&)> all_logits;
};

// The data.train.sweeps the checkpoint's config names (0 when none): the multi-sweep input the
// model expects at eval and infer.
int64_t trained_sweeps(const LoadedSegmentor& model);

// `checkpoint_path`: a checkpoint file or a work folder (its checkpoints/last.ckpt).
// Throws std::runtime_error naming the file and the problem (missing, corrupt or truncated, not a
// segmentor's stage, config that does not build, weights that do not match the config).
LoadedSegmentor load_segmentor(const std::string& checkpoint_path);

// The label map a data source uses, found without opening the dataset: its "label_map", else its
// root's dataset.json, else the layout's default (semantickitti / nuscenes). Null when none of
// them is available (e.g. the root no longer exists and the layout is "auto").
std::shared_ptr<const data::LabelMap> find_label_map(const data::DatasetSpec& spec);

}  // namespace limoe::stages

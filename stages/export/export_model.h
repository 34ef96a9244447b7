// TorchScript export of trained segmentors (docs/architecture.md section 9): a file whose
// forward(points: Tensor[N, 4] float32) -> Tensor[N, C] gives the logits of a single-view model
// or of the SMS ensemble, for any N, loadable with torch::jit::load / torch.jit.load once
// liblimoe_ops is loaded. Not for: training, batches of several scans (one scan per call) or the
// command line (tools/command_export.cc).
#pragma once

#include <torch/csrc/jit/api/module.h>

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "backbones/backbone.h"

namespace limoe::stages {

class SegmentationModelImpl;
class SmsModelImpl;

// What the exported file records about its origin (metadata, see docs/export.md).
struct ExportInfo {
  std::string stage;                     // "probe" | "finetune" | "sms" | "" (built in code)
  std::string source;                    // checkpoint path ("" when built in code)
  nlohmann::json config = nlohmann::json::object();  // the resolved config of the source
  std::vector<std::string> class_names;  // empty: "class_<i>"
  // "fp32" | "bf16": the nets were converted by backbones::apply_precision before scripting
  // (their weights are stored bf16 and the script casts between layers).
  std::string precision = "fp32";
};

// Names of the metadata inside the file: an extra file (JSON) and module attributes.
inline constexpr const char* kExportMetadataFile = "limoe_metadata.json";

// Scripted copies of native models (taken in eval mode; the native model is left in the mode it
// was in). Weights are copied, so the native model may change afterwards.
// Single view: backbone per-point features -> Linear head.
torch::jit::Module script_segmentation_model(SegmentationModelImpl& model, const ExportInfo& info);
// SMS: every net's own head logits -> MoE layer (eval: no noise). net order = the gates' order.
torch::jit::Module script_sms_model(SmsModelImpl& model, const ExportInfo& info);
// One backbone with its own head (its BackboneOutput::logits), e.g. an SMS expert alone.
torch::jit::Module script_backbone_logits(backbones::Backbone& net, const ExportInfo& info);

// The metadata JSON stored in a scripted module (also readable as module attributes).
nlohmann::json export_metadata(const torch::jit::Module& module);

// Saves atomically (path + ".tmp", then rename), with the metadata as an extra file.
void save_exported(const torch::jit::Module& module, const std::string& out_path);

// Loads a checkpoint of probe / finetune / sms (stages/eval/segmentor.h) and writes the export.
// Throws naming the file when the checkpoint is missing or corrupt. Returns the metadata written.
// `precision` "bf16" stores and runs the nets in bf16 (stages/eval/precision.h; refused with the
// reason on a CPU without AVX512_BF16).
nlohmann::json export_model(const std::string& checkpoint, const std::string& out_path,
                            const std::string& precision = "fp32");

}  // namespace limoe::stages

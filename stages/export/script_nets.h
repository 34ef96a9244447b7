// TorchScript source for the native nets in eval mode (MinkUNet-34, SPVCNN, FRNet, the Linear
// head and the MoE layer), written op for op as their C++ forward on one scan, with the kernel
// maps built inside the script. Not for: training-mode behaviour (dropout, BN statistics, MoE
// noise) or the file format and metadata (stages/export/export_model.h).
#pragma once

#include <torch/nn/modules/linear.h>

#include <string>
#include <vector>

#include "backbones/backbone.h"
#include "stages/export/script_writer.h"
#include "stages/common/moe_layer.h"

namespace limoe::stages {

// Variables of the emitted code that hold one net's per-point outputs.
struct ScriptedNet {
  std::string point_feats;  // [N, D] float32
  std::string logits;       // [N, C] float32 from the net's own head ("" when not asked for)
};

// The method source every exported module shares (coordinate lookup of SPVCNN's fusions).
std::string script_helper_methods();

// Lines that check `points` ([N, >=4] float32, N >= 1, finite) and define `batch` ([N] int64
// zeros: one scan).
void emit_input_checks(ScriptWriter& w);

// The code of `net` (eval mode) on the variables `points` / `batch`. `prefix` is the native
// module path of the net ("backbone", "range.backbone") and names its weights in the module.
// want_logits: also the logits of the net's own head (what SMS mixes); throws when it has none.
ScriptedNet emit_backbone(ScriptWriter& w, backbones::Backbone& net, const std::string& prefix,
                          bool want_logits);

// torch.linear(x, weight, bias) with the weights of `linear`.
std::string emit_linear(ScriptWriter& w, torch::nn::LinearImpl& linear, const std::string& x,
                        const std::string& prefix);

// The MoE layer in eval mode over the expert variables (each [N, D]); returns the fused [N, D].
// Throws when the layer keeps its noise in eval (the export would not be deterministic).
std::string emit_moe(ScriptWriter& w, MoELayerImpl& moe, const std::vector<std::string>& experts,
                     const std::string& prefix);

}  // namespace limoe::stages

// `--precision fp32|bf16` of eval, infer, export and the benches: the option text, and a loaded
// segmentor turned into its bf16 form (backbones/precision.h: BN folded, heavy layers bf16).
// Not for: what runs in bf16 and why (backbones/precision.h) or training (fp32 only).
#pragma once

#include <string>

#include "backbones/precision.h"
#include "stages/eval/segmentor.h"

namespace limoe::stages {

// The help text every command shows for --precision.
inline constexpr const char* kPrecisionHelp =
    "fp32 | bf16: bf16 runs the sparse / 2D convs and SPVCNN's point MLPs in bfloat16 (fp32 sums, BatchNorm "
    "folded), heads and the MoE gate in fp32; needs a CPU with AVX512_BF16 (docs/evaluation.md)";

// `precision` ("fp32" | "bf16", else std::invalid_argument naming --precision). fp32 returns
// `s` unchanged; bf16 checks that this CPU can (std::runtime_error with the reason, naming `who`),
// then converts every expert of s.model in place (the classifier heads and the MoE layer stay
// fp32, so logits() stays [P, C] float32) and records the precision in s.precision.
LoadedSegmentor with_precision(LoadedSegmentor s, const std::string& precision, const std::string& who);

}  // namespace limoe::stages

// `export --tta N`: an exported segmentor wrapped so that its forward votes over the TTA views of
// docs/evaluation.md §7 (sum of softmax scores, as `eval --tta N`). Not for: the single-view
// export itself (export_model.h) or the views (stages/eval/tta.h).
#pragma once

#include <torch/csrc/jit/api/module.h>

#include <cstdint>
#include <string>

namespace limoe::stages {

// A module whose forward(points [N, 4] float32) returns [N, C] float32 = Σ_views softmax(
// single.forward(view(points)), 1) for the views of tta_views(n); `single` becomes its submodule
// "single_view". Metadata: the single view's, with "tta", "tta_views" and "output" updated.
// n = 1 returns `single` unchanged; a bad n throws naming --tta.
torch::jit::Module wrap_with_tta(const torch::jit::Module& single, int64_t n);

// Loads an exported file, wraps it (wrap_with_tta) and writes it back atomically.
void bake_tta_into_export(const std::string& path, int64_t n);

}  // namespace limoe::stages

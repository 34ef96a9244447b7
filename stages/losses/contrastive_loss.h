// The superpixel/superpoint InfoNCE loss of stage 1 (image-to-LiDAR) and of CML (student vs MoE).
// Not for: pooling the embeddings (ops segment_mean) or choosing the kept superpixels.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>

namespace limoe::stages::losses {

// Which denominator the softmax uses.
enum class ContrastiveForm {
  // loss_i = -log( exp(s_ii) / sum_j exp(s_ij) ): CE(k q^T / tau, arange), the form of the
  // released code (docs/upstream.md 1.6). The default.
  kReleased,
  // loss_i = -log( exp(s_ii) / sum_{j != i} exp(s_ij) ): the paper's eq. 3 as printed (with the
  // minus sign the printed equation drops). It can be negative and needs S >= 2.
  kPaperEq3,
};

// "released" | "paper_eq3"; anything else throws naming the value.
ContrastiveForm parse_contrastive_form(const std::string& name);
std::string to_string(ContrastiveForm form);

constexpr double kDefaultTemperature = 0.07;

// k: [S, D] floating: one embedding per kept superpixel from the 3D side (superpoints; in CML the
//    student's K^l). q: [S, D] same dtype: the matching targets (superpixels; in CML K^moe); row i
//    of k and of q describe the same superpixel. Neither is re-normalised here: the released code
//    L2-normalises the per-point / per-pixel features before pooling and not after.
// s_ij = k_i . q_j / temperature; returns mean_i loss_i (see ContrastiveForm). S = 0 gives 0
// (connected to the graph).
at::Tensor contrastive_loss(const at::Tensor& k, const at::Tensor& q,
                            double temperature = kDefaultTemperature,
                            ContrastiveForm form = ContrastiveForm::kReleased);

}  // namespace limoe::stages::losses

// FRNet's boundary loss on range-view predictions (BF1 between 3x3 max-pool boundary maps of the
// one-hot labels and of the softmax), the range term of SMS. Not for: point or voxel outputs.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace limoe::stages::losses {

// probs: [B, C, H, W] floating: class probabilities (softmax over dim 1) of range images.
// labels: [B, H, W] integral: class ids in [0, C) or ignore_index.
// Y = one-hot(labels) [B, C, H, W]; Y_b = maxpool3x3(1 - Y) - (1 - Y), P_b = maxpool3x3(1 - P)
// - (1 - P) (stride 1, pad 1, padding never wins the max); per sample b and class c:
// Prec = sum P_b Y_b / (sum P_b + 1e-7), Rec = sum P_b Y_b / (sum Y_b + 1e-7),
// BF1 = 2 Prec Rec / (Prec + Rec + 1e-7); loss = mean over (b, c) of 1 - BF1.
// Ignore handling:
//  - ignore_index in [0, C): it is one more one-hot class (FRNet, whose heads include the ignore
//    class; docs/upstream.md 2.5), exactly the formula above.
//  - ignore_index outside [0, C) (this project's ignore = C): ignored pixels (empty pixels of the
//    range image included) are taken out: they are left out of every 3x3 max, and Y_b, P_b are 0
//    there, so they neither are nor create boundaries. An image with no labelled pixel gives
//    Y_b = P_b = 0 and its terms are 1 - 0 = 1 (as FRNet does for a class with no boundary).
at::Tensor boundary_loss_from_probs(const at::Tensor& probs, const at::Tensor& labels,
                                    int64_t ignore_index);

// The same on logits [B, C, H, W]: softmax over dim 1 first (as FRNet's BoundaryLoss).
at::Tensor boundary_loss(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index);

// FRNet's treatment of unlabelled pixels for a head with NO output for them (this project's heads
// predict C classes, FRNet's C + 1 with the ignore class as the last one): labels equal to
// ignore_index (which must lie outside [0, C)) become one-hot class C, so Y = one-hot over C + 1
// classes and, in every predicted channel c < C, an unlabelled pixel is "not c": a class next to an
// empty pixel has a boundary there, exactly as in FRNet. Nothing is masked; the 3x3 maxima and sums
// run over every pixel. The loss is the mean over (b, c < C) of 1 - BF1: the ignore channel's own
// term is left out, as there is no prediction for it (FRNet's term for it would be a mean over
// C + 1 channels including a prediction we do not have).
at::Tensor boundary_loss_unlabelled_as_class_from_probs(const at::Tensor& probs,
                                                        const at::Tensor& labels,
                                                        int64_t ignore_index);
at::Tensor boundary_loss_unlabelled_as_class(const at::Tensor& logits, const at::Tensor& labels,
                                             int64_t ignore_index);

}  // namespace limoe::stages::losses

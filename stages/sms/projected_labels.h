// Point labels carried to the other views for SMS's view-specific losses: per voxel
// (Point2Voxel(Y): the first point's label as upstream, or a vote) and per range-image pixel
// (Point2Range(Y), a vote). Not for: the losses.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace limoe::stages {

// labels [P] int64 in [0, C) or C (ignore); groups [P] int64 in [0, G): the voxel / pixel of each
// point. Returns [G] int64: per group the most frequent non-ignored label (ties: the lowest class
// id); C for groups with no labelled point (empty pixels included). Upstream FRNet lets the ignore
// label vote too; leaving it out keeps a pixel with one labelled and two unlabelled points labelled.
at::Tensor majority_labels(const at::Tensor& labels, const at::Tensor& groups, int64_t num_groups, int64_t num_classes);

// labels [P] int64 in [0, C] (C = ignore); groups [P] int64 in [0, G). Returns [G] int64: per group
// the label of its FIRST point (lowest index in the batch's point order, i.e. the scan's file order:
// augmentation never reorders points), ignore included: a voxel whose first point is unlabelled is
// unlabelled. C for groups with no point. This is LiMoE's / SuperFlow's voxel label: their
// preprocessor keeps np.unique(..., return_index=True) of the voxel hashes, the first occurrence in
// the loaded point order (their segmentation pipelines have no PointShuffle), and the head indexes
// the point labels with it (docs/upstream.md 1.5).
at::Tensor first_point_labels(const at::Tensor& labels, const at::Tensor& groups, int64_t num_groups, int64_t num_classes);

// The [B, H, W] range-image labels of points at (batch_index, rows, cols).
at::Tensor range_image_labels(const at::Tensor& labels, const at::Tensor& batch_index, const at::Tensor& rows,
                              const at::Tensor& cols, int64_t batch_size, int64_t height, int64_t width,
                              int64_t num_classes);

}  // namespace limoe::stages

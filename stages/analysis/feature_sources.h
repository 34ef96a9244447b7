// The per-point features a checkpoint gives, for the feature-similarity maps of `analyze
// --similarity` (the paper's qualitative figures): stage 1's 3D-head embeddings (and its frozen
// image encoder + 2D head for pixels), the CML student's embeddings, a probe / fine-tune / convert
// backbone's point features, every SMS net's point features. Not for: pictures (similarity_maps.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "backbones/backbone.h"
#include "limoe/geometry/image_pairing.h"

namespace limoe::stages::analysis {

// Pixel features of a 2D teacher: normalised images [V, 3, h, w] -> [V, D, h, w] (the stage-1
// image encoder, then the 2D head: unit vectors in the 3D head's embedding space).
using PixelFeatures = std::function<at::Tensor(const at::Tensor& images)>;

struct ImageTeacher {
  std::string path;                  // the stage-1 checkpoint it came from
  PixelFeatures pixel_features;
  geometry::PairingOptions pairing;  // the stage-1 image size and normalisation (no superpixels)
  int64_t dim = 0;                   // D of the pixel features
};

// One feature set: `point_features` gives [P, D] rows in the batch's point order (eval mode, no
// grad). `teacher` is set when the features live in a 2D teacher's space (stage 1: its own).
struct FeatureSource {
  std::string name;      // file-name part: "<stage>-<net>" ("pretrain-minkunet34", "sms-range-frnet")
  std::string stage;     // pretrain | cml | probe | finetune | sms | convert
  std::string net;       // backbone registry type
  std::string features;  // "embedding" (stage-1 3D head, unit rows) | "backbone" (the trunk's point_feats)
  std::function<at::Tensor(const backbones::BackboneInput&)> point_features;
  std::shared_ptr<ImageTeacher> teacher;
};

struct FeatureCheckpoint {
  std::string path;
  std::string stage;
  int64_t step = 0;
  std::vector<FeatureSource> sources;  // one; SMS: one per net in gate order
};

// `path`: a checkpoint file or a work folder (its checkpoints/last.ckpt). The stage is the one the
// checkpoint records (extra.stage; older files: told from the config's sections). Throws naming
// the file: missing, corrupt, a stage without LiDAR features (pretrain-2d), a config that no
// longer builds, weights that do not match it.
FeatureCheckpoint load_feature_checkpoint(const std::string& path);

// The image encoder + 2D head of a stage-1 checkpoint (for a CML student: `--image-encoder`).
// Throws naming the file when it is not a stage-1 checkpoint.
std::shared_ptr<ImageTeacher> load_image_teacher(const std::string& path);

// Cosine similarity of every row of feats [N, D] to row `query`: f_i . f_q / (max(|f_i|, eps)
// max(|f_q|, eps)), eps = 1e-12, computed in float64; returns [N] float32.
at::Tensor cosine_similarity_to(const at::Tensor& feats, int64_t query);

// The same against a given vector q [D]: rows of feats [N, D] (or pixels of [D, H, W] -> [H, W]).
at::Tensor cosine_similarity_to_vector(const at::Tensor& feats, const at::Tensor& q);

}  // namespace limoe::stages::analysis

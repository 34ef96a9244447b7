// load_feature_checkpoint: checkpoint -> recorded stage -> that stage's model -> feature functions.
#include "stages/analysis/feature_sources.h"

#include <ATen/ATen.h>

#include <filesystem>
#include <stdexcept>

#include "limoe/config/config.h"
#include "stages/cml/cml_task.h"
#include "stages/engine/checkpoint.h"
#include "stages/engine/trainer.h"
#include "stages/eval/segmentor.h"
#include "stages/pretrain/pretrain_task.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"

namespace limoe::stages::analysis {
namespace {
namespace fs = std::filesystem;

std::string checkpoint_file(const std::string& path) {
  if (!fs::is_directory(path)) {
    if (!fs::exists(path)) throw std::runtime_error(path + ": checkpoint file not found");
    return path;
  }
  const fs::path last = fs::path(path) / "checkpoints" / "last.ckpt";
  if (!fs::exists(last)) throw std::runtime_error(path + ": a folder without checkpoints/last.ckpt");
  return last.string();
}

// The stage a checkpoint records, else the one its config's sections tell.
std::string recorded_stage(const Checkpoint& ckpt, const nlohmann::json& cfg) {
  if (ckpt.extra.contains("stage") && ckpt.extra["stage"].is_string()) return ckpt.extra["stage"].get<std::string>();
  if (cfg.contains("pretrain_2d")) return "pretrain-2d";
  if (cfg.contains("pretrain")) return "pretrain";
  const bool model = cfg.contains("model") && cfg["model"].is_object();
  if (cfg.contains("cml") || (model && cfg["model"].contains("student"))) return "cml";
  return "segmentor";  // probe / finetune / sms / convert: load_segmentor tells them apart
}

nlohmann::json parsed_config(const Checkpoint& ckpt, const std::string& path) {
  try {
    nlohmann::json j = nlohmann::json::parse(ckpt.config);
    if (!j.is_object()) throw std::runtime_error("not a JSON object");
    return j;
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": the stored config is not a valid JSON object: " + e.what());
  }
}

// Embeddings of stage 1's 3D head brought to the points (voxel nets: one row per voxel, gathered).
at::Tensor embed_points(backbones::Backbone& backbone, Head3dImpl& head, const backbones::BackboneInput& in) {
  const backbones::BackboneOutput out = backbone.forward(in);
  if (out.voxel_feats.defined() && out.point_to_voxel.defined())
    return head.forward(out.voxel_feats).index_select(0, out.point_to_voxel);
  if (!out.point_feats.defined()) throw std::runtime_error("backbone " + backbone.type_name() + " gave no point_feats");
  return head.forward(out.point_feats);
}

struct LoadedPretrain {
  PretrainConfig cfg;
  std::shared_ptr<PretrainModelImpl> model;
};

LoadedPretrain load_pretrain(const Checkpoint& ckpt, const nlohmann::json& j, const std::string& path) {
  config::ConfigObject root(j, "", path + " (stored config)");
  EngineConfig::read(root);
  LoadedPretrain p{PretrainConfig::read(root), nullptr};
  root.finish();
  try {
    p.model = std::make_shared<PretrainModelImpl>(p.cfg.backbone, p.cfg.image_encoder, p.cfg.embed_dim);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": building the stage-1 model of the stored config: " + e.what());
  }
  load_module_state(*p.model, ckpt.model, path);
  p.model->eval();
  return p;
}

std::shared_ptr<ImageTeacher> teacher_of(const LoadedPretrain& p, const std::string& path) {
  auto t = std::make_shared<ImageTeacher>();
  t->path = path;
  t->pairing = p.cfg.pairing;
  t->pairing.compute_superpixels = false;
  t->dim = p.cfg.embed_dim;
  auto model = p.model;
  t->pixel_features = [model](const at::Tensor& images) {
    torch::NoGradGuard no_grad;
    return model->head_2d->forward(model->image_encoder->forward(images), images.size(2), images.size(3));
  };
  return t;
}

FeatureSource segmentor_source(const LoadedSegmentor& s, const std::string& net,
                               std::function<at::Tensor(const backbones::BackboneInput&)> f) {
  FeatureSource src;
  src.stage = s.stage;
  src.net = net;
  src.name = s.stage + "-" + net;
  src.features = "backbone";
  src.point_features = std::move(f);
  return src;
}

}  // namespace

std::shared_ptr<ImageTeacher> load_image_teacher(const std::string& path_in) {
  const std::string path = checkpoint_file(path_in);
  const Checkpoint ckpt = load_checkpoint(path);
  const nlohmann::json j = parsed_config(ckpt, path);
  const std::string stage = recorded_stage(ckpt, j);
  if (stage != "pretrain")
    throw std::runtime_error(path + ": --image-encoder needs a stage-1 (pretrain) checkpoint (its image encoder and "
                             "2D head); this one is a " + stage + " checkpoint");
  return teacher_of(load_pretrain(ckpt, j, path), path);
}

FeatureCheckpoint load_feature_checkpoint(const std::string& path_in) {
  FeatureCheckpoint fc;
  fc.path = checkpoint_file(path_in);
  const std::string& path = fc.path;
  const Checkpoint ckpt = load_checkpoint(path);  // names the file when truncated or corrupt
  fc.step = ckpt.step;
  const nlohmann::json j = parsed_config(ckpt, path);
  fc.stage = recorded_stage(ckpt, j);
  if (fc.stage == "pretrain-2d")
    throw std::runtime_error(path + ": a pretrain-2d checkpoint is an image encoder, it has no LiDAR features; give a "
                             "pretrain, cml, probe, finetune or sms checkpoint (image maps use a stage-1 checkpoint's "
                             "encoder)");
  if (fc.stage == "pretrain") {
    const LoadedPretrain p = load_pretrain(ckpt, j, path);
    FeatureSource src;
    src.stage = "pretrain";
    src.net = p.model->backbone->type_name();
    src.name = "pretrain-" + src.net;
    src.features = "embedding";
    auto model = p.model;
    src.point_features = [model](const backbones::BackboneInput& in) {
      torch::NoGradGuard no_grad;
      return embed_points(*model->backbone, *model->head_3d, in);
    };
    src.teacher = teacher_of(p, path);
    fc.sources.push_back(std::move(src));
    return fc;
  }
  if (fc.stage == "cml") {
    config::ConfigObject root(j, "", path + " (stored config)");
    EngineConfig::read(root);
    const CmlConfig cfg = CmlConfig::read(root);
    root.finish();
    std::shared_ptr<CmlModelImpl> model;
    try {
      model = std::make_shared<CmlModelImpl>(cfg, /*load_weights=*/false);
    } catch (const std::exception& e) {
      throw std::runtime_error(path + ": building the CML model of the stored config: " + e.what());
    }
    load_module_state(*model, ckpt.model, path);
    model->eval();
    FeatureSource src;
    src.stage = "cml";
    src.net = model->student->backbone->type_name();
    src.name = "cml-" + cfg.student.name + "-" + src.net;
    src.features = "embedding";
    src.point_features = [model](const backbones::BackboneInput& in) {
      torch::NoGradGuard no_grad;
      return model->student->forward(in).to_points();
    };
    fc.sources.push_back(std::move(src));
    return fc;
  }
  const LoadedSegmentor s = load_segmentor(path);
  fc.stage = s.stage;
  if (auto* seg = dynamic_cast<SegmentationModelImpl*>(s.model.get())) {
    auto model = std::static_pointer_cast<SegmentationModelImpl>(s.model);
    fc.sources.push_back(segmentor_source(s, seg->backbone->type_name(), [model](const backbones::BackboneInput& in) {
      torch::NoGradGuard no_grad;
      model->eval();
      return model->backbone->forward(in).point_feats;
    }));
  } else if (auto* sms = dynamic_cast<SmsModelImpl*>(s.model.get())) {
    auto model = std::static_pointer_cast<SmsModelImpl>(s.model);
    for (size_t k = 0; k < sms->nets.size(); ++k) {
      FeatureSource src = segmentor_source(s, sms->nets[k]->type_name(), [model, k](const backbones::BackboneInput& in) {
        torch::NoGradGuard no_grad;
        model->eval();
        return model->nets[k]->forward(in).point_feats;
      });
      src.name = "sms-" + s.net_names[k] + "-" + src.net;
      fc.sources.push_back(std::move(src));
    }
  } else {
    throw std::runtime_error(path + ": a " + s.stage + " checkpoint of an unknown model kind");
  }
  return fc;
}

at::Tensor cosine_similarity_to_vector(const at::Tensor& feats, const at::Tensor& q) {
  TORCH_CHECK(q.dim() == 1, "cosine_similarity_to_vector: q must be [D]");
  constexpr double eps = 1e-12;
  const at::Tensor qd = q.to(at::kDouble);
  const at::Tensor qn = qd / std::max(qd.norm().item<double>(), eps);
  if (feats.dim() == 2) {
    TORCH_CHECK(feats.size(1) == q.size(0), "cosine similarity: features have ", feats.size(1), " channels, the query ",
                q.size(0));
    const at::Tensor f = feats.to(at::kDouble);
    return (f.matmul(qn) / f.norm(2, {1}).clamp_min(eps)).to(at::kFloat);
  }
  TORCH_CHECK(feats.dim() == 3 && feats.size(0) == q.size(0), "cosine similarity: pixel features must be [D, H, W] with D = ",
              q.size(0), ", got ", feats.sizes());
  const at::Tensor f = feats.to(at::kDouble);
  return ((f * qn.view({-1, 1, 1})).sum(0) / f.norm(2, {0}).clamp_min(eps)).to(at::kFloat);
}

at::Tensor cosine_similarity_to(const at::Tensor& feats, int64_t query) {
  TORCH_CHECK(feats.dim() == 2, "cosine_similarity_to: features must be [N, D], got ", feats.sizes());
  TORCH_CHECK(query >= 0 && query < feats.size(0), "cosine_similarity_to: query ", query, " outside [0, ", feats.size(0), ")");
  return cosine_similarity_to_vector(feats, feats[query]);
}

}  // namespace limoe::stages::analysis

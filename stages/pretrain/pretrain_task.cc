// PretrainTask: config reading, item building on loader threads, the stage-1 forward and loss.
#include "stages/pretrain/pretrain_task.h"

#include <stdexcept>

#include "backbones/registry.h"
#include "stages/common/superpoint_setup.h"
#include "stages/common/superpixel_pooling.h"
#include "stages/pretrain/view_consistent_superpixels.h"
#include "stages/pretrain/superflow_batch.h"

namespace limoe::stages {
namespace {

std::array<float, 3> read_triple(config::ConfigObject& obj, const std::string& key, std::array<float, 3> fallback) {
  if (!obj.has(key)) return obj.get<std::array<float, 3>>(key, fallback);
  const auto v = obj.require<std::vector<double>>(key);
  if (v.size() != 3) obj.fail(key, "expected 3 numbers (R, G, B)");
  return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

}  // namespace

PretrainConfig PretrainConfig::read(config::ConfigObject& root) {
  PretrainConfig c;
  root.get<std::string>("description", "");
  {
    auto model = root.object("model");
    c.backbone = model.raw("backbone");
    c.image_encoder = model.raw("image_encoder");
    c.embed_dim = model.get<int64_t>("embed_dim", c.embed_dim);
    if (c.embed_dim < 1) model.fail("embed_dim", "must be >= 1");
    model.finish();
  }
  // Stage 1 validates nothing (docs/upstream.md 1.3: no validation); a shared dataset base may still
  // name a val set for the later stages.
  c.train_data = read_superpoint_train_data(root, ValData::kIgnore, "stage 1 (pretrain)");
  if (root.has("pretrain")) {
    auto p = root.object("pretrain");
    read_superpoint_keys(p, c.temperature, c.form, c.pairing, c.superpixel_cache);
    try {
      c.paradigm = parse_paradigm(p.get<std::string>("paradigm", "slidr"));
    } catch (const std::runtime_error& e) {
      p.fail("paradigm", e.what());
    }
    if (c.paradigm == Paradigm::kSuperflow)
      c.superflow = p.has("superflow") ? SuperflowConfig::read(p.object("superflow")) : SuperflowConfig{};
    else if (p.has("superflow"))
      p.fail("superflow", "only read with \"paradigm\": \"superflow\"");
    if (p.has("image")) {
      auto im = p.object("image");
      read_image_size(im, c.pairing);
      c.image_flip = im.get<double>("flip", c.image_flip);
      c.pairing.mean = read_triple(im, "mean", c.pairing.mean);
      c.pairing.stddev = read_triple(im, "std", c.pairing.stddev);
      if (!(c.image_flip >= 0 && c.image_flip <= 1)) im.fail("flip", "probability must be in [0, 1]");
      im.finish();
    }
    p.finish();
  }
  c.augment = AugmentConfig::read_section(root);
  return c;
}

PretrainModelImpl::PretrainModelImpl(const nlohmann::json& backbone_cfg, const nlohmann::json& encoder_cfg,
                                     int64_t embed_dim) {
  backbone = register_module("backbone", backbones::build_backbone(backbone_cfg, "model.backbone"));
  image_encoder = register_module("image_encoder", backbones::build_image_encoder(encoder_cfg, "model.image_encoder"));
  // The teacher is frozen (docs/upstream.md 1.2): no gradient, eval mode (set_train_mode keeps it).
  for (auto& p : image_encoder->parameters()) p.set_requires_grad(false);
  head_2d = register_module("head_2d", Head2d(image_encoder->feature_dim(), embed_dim));
  head_3d = register_module("head_3d", Head3d(backbone->feature_dim(), embed_dim));
}

PretrainItem make_pretrain_item(const data::Scan& scan, const geometry::PairingOptions& pairing, double flip,
                                const AugmentConfig& augment, SuperpixelCache& cache, Rng& rng) {
  return make_frame_item(scan, pairing, flip, augment, SuperpixelSource::kSlic, 0, cache, rng);
}

PretrainItem make_frame_item(const data::Scan& scan, const geometry::PairingOptions& pairing, double flip,
                             const AugmentConfig& augment, SuperpixelSource source, int64_t num_classes,
                             SuperpixelCache& cache, Rng& rng, std::vector<bool>* flipped) {
  if (scan.cameras.empty())
    throw std::runtime_error(scan.source + ": stage 1 needs camera images, the scan has no camera");
  const AugmentParams params = sample_augment(augment, rng);
  PretrainItem item;
  geometry::PairingOptions with_slic = pairing, without_slic = pairing;
  with_slic.compute_superpixels = true;
  without_slic.compute_superpixels = false;
  const std::string key = scan.id.empty() ? scan.source : scan.id;
  if (flipped) flipped->clear();
  for (const auto& cam : scan.cameras) {
    geometry::CameraView view;
    if (source == SuperpixelSource::kClassMask) {
      view = geometry::make_camera_view(scan, cam, without_slic);
      view.superpixels = class_superpixels(view.class_mask, num_classes, scan.source + " camera " + cam.name);
      view.num_superpixels = num_classes + 1;
    } else {
      bool built = false;
      at::Tensor sp = cache.get(key, cam.name, [&] {
        view = geometry::make_camera_view(scan, cam, with_slic);
        built = true;
        return view.superpixels;
      });
      if (!built) view = geometry::make_camera_view(scan, cam, without_slic);
      view.superpixels = sp;
      view.num_superpixels = sp.numel() ? sp.max().item<int64_t>() + 1 : 0;
    }
    const bool mirror = rng.bernoulli(flip);
    if (mirror) view = geometry::flip_horizontal(view);
    if (flipped) flipped->push_back(mirror);
    item.views.push_back(std::move(view));
  }
  item.scan = apply_augment(scan, params);
  for (auto& cam : item.scan.cameras) {
    cam.image = at::Tensor();  // the views hold what the loss needs; keep batches small
    cam.class_mask = at::Tensor();
  }
  return item;
}

TrainBatch collate_pretrain(std::vector<PretrainItem> items) {
  TrainBatch b;
  std::vector<data::Scan> scans;
  std::vector<int64_t> counts;
  for (const auto& it : items)
    for (const auto& v : it.views) counts.push_back(v.num_superpixels);
  const GlobalSuperpixels g = global_superpixel_offsets(counts);
  std::vector<at::Tensor> images, pixel_ids, pair_points, pair_ids;
  int64_t point_offset = 0;
  size_t view_index = 0;
  for (auto& it : items) {
    for (const auto& v : it.views) {
      const int64_t off = g.offsets[view_index++];
      images.push_back(v.image);
      pixel_ids.push_back(v.superpixels + off);
      pair_points.push_back(v.point_index + point_offset);
      // Superpixel under each paired pixel (rows/cols at the network size, after any flip).
      const int64_t w = v.superpixels.size(1);
      pair_ids.push_back(v.superpixels.reshape({-1}).index_select(0, v.rows * w + v.cols) + off);
    }
    point_offset += it.scan.num_points();
    scans.push_back(std::move(it.scan));
  }
  b.scans = data::collate(std::move(scans));
  b.tensors["images"] = at::stack(images);
  b.tensors["pixel_ids"] = at::stack(pixel_ids);
  b.tensors["pair_points"] = pair_points.empty() ? at::empty({0}, at::kLong) : at::cat(pair_points);
  b.tensors["pair_ids"] = pair_ids.empty() ? at::empty({0}, at::kLong) : at::cat(pair_ids);
  b.tensors["num_superpixels"] = at::scalar_tensor(g.total(), at::kLong);
  return b;
}

PretrainTask::PretrainTask(PretrainConfig cfg)
    : SuperpointTask(cfg.train_data, cfg.superpixel_cache, cfg.pairing), cfg_(std::move(cfg)) {}

std::shared_ptr<torch::nn::Module> PretrainTask::build_model() {
  return std::make_shared<PretrainModelImpl>(cfg_.backbone, cfg_.image_encoder, cfg_.embed_dim);
}

TrainBatch PretrainTask::make_batch(const BatchPlan& plan) const {
  if (cfg_.paradigm == Paradigm::kSuperflow) {
    std::vector<SuperflowItem> items;
    for (const auto& ref : plan.items) {
      Rng rng = ref.rng();
      items.push_back(make_superflow_item(*data_, ref.index, cfg_, *cache_, rng));
    }
    TrainBatch b = collate_superflow(std::move(items), cfg_.superflow.superpixels, cfg_.superflow.uses_neighbours());
    b.plan = plan;
    return b;
  }
  std::vector<PretrainItem> items;
  items.reserve(plan.items.size());
  for (const auto& ref : plan.items) {
    Rng rng = ref.rng();
    items.push_back(make_pretrain_item(keyed_scan(*data_, ref.index), cfg_.pairing, cfg_.image_flip, cfg_.augment, *cache_, rng));
  }
  TrainBatch b = collate_pretrain(std::move(items));
  b.plan = plan;
  return b;
}

PretrainForward pretrain_forward(PretrainModelImpl& m, const TrainBatch& batch, double temperature,
                                 losses::ContrastiveForm form) {
  const auto& t = batch.tensors;
  for (const char* key : {"images", "pixel_ids", "pair_points", "pair_ids", "num_superpixels"})
    if (!t.count(key)) throw std::runtime_error(std::string("pretrain: batch lacks \"") + key + "\"");
  backbones::BackboneInput in = backbones::BackboneInput::from_batch(batch.scans);
  const backbones::BackboneOutput out = m.backbone->forward(in);
  const at::Tensor& pair_points = t.at("pair_points");
  torch::Tensor feats, rows;
  if (out.voxel_feats.defined() && out.point_to_voxel.defined()) {
    // Voxel nets: one embedding per voxel; a pair reaches it through the point's voxel.
    feats = m.head_3d->forward(out.voxel_feats);
    rows = out.point_to_voxel.index_select(0, pair_points);
  } else {
    // Range/point nets (FRNet): one embedding per point.
    feats = m.head_3d->forward(out.point_feats);
    rows = pair_points;
  }
  const at::Tensor& images = t.at("images");
  torch::Tensor img_feats;
  {
    torch::NoGradGuard no_grad;
    img_feats = m.image_encoder->forward(images);
  }
  const int64_t total = t.at("num_superpixels").item<int64_t>();
  // q of every superpixel: the mean of the 2D head's unit vectors over all its pixels, fused
  // (the full-resolution maps are never built).
  const torch::Tensor q_all = m.head_2d->pool(img_feats, t.at("pixel_ids"), total);
  const PooledSuperpixels pooled = pool_superpixels(feats, rows, t.at("pair_ids"), q_all);
  PretrainForward f;
  f.k = pooled.k;
  f.q = pooled.q;
  f.kept = pooled.kept.size(0);
  f.pairs = pair_points.size(0);
  f.loss = losses::contrastive_loss(pooled.k, pooled.q, temperature, form);
  return f;
}

PretrainForward PretrainTask::forward(PretrainModelImpl& m, const TrainBatch& batch) const {
  return pretrain_forward(m, batch, cfg_.temperature, cfg_.form);
}

LossDict PretrainTask::compute_loss(torch::nn::Module& model, const TrainBatch& batch) {
  auto* m = dynamic_cast<PretrainModelImpl*>(&model);
  if (!m) throw std::runtime_error("pretrain: the model is not a PretrainModel");
  if (cfg_.paradigm == Paradigm::kSuperflow) {
    const SuperflowForward f = superflow_forward(*m, batch, cfg_);
    LossDict d;
    d["loss"] = f.losses.total;
    d["loss_spatial"] = f.losses.spatial.detach();
    d["loss_d2s"] = f.losses.d2s.detach();
    d["loss_temporal"] = f.losses.temporal.detach();
    d["kept_superpixels"] = torch::scalar_tensor(static_cast<double>(f.kept), torch::kDouble);
    d["dense_points"] = torch::scalar_tensor(static_cast<double>(f.dense_points), torch::kDouble);
    d["sweeps_used"] = torch::scalar_tensor(static_cast<double>(f.sweeps_used), torch::kDouble);
    return d;
  }
  const PretrainForward f = forward(*m, batch);
  LossDict d;
  d["loss"] = f.loss;
  d["kept_superpixels"] = torch::scalar_tensor(static_cast<double>(f.kept), torch::kDouble);
  return d;
}

NamedParameters PretrainTask::trainable_parameters(torch::nn::Module& model) const {
  return trainable_parameters_except(model, "image_encoder.");
}

void PretrainTask::set_train_mode(torch::nn::Module& model) {
  model.train();
  if (auto* m = dynamic_cast<PretrainModelImpl*>(&model)) m->image_encoder->eval();
}

}  // namespace limoe::stages

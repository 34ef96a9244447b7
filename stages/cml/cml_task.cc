// CmlTask: config reading, batches with per-net augmented views and superpoints, the CML forward
// (frozen experts -> MoE -> superpoint pooling vs the student), loadings.
#include "stages/cml/cml_task.h"

#include <ATen/ATen.h>

#include <filesystem>
#include <stdexcept>

#include "ops/segment_mean.h"
#include "stages/common/eval_record.h"
#include "stages/pretrain/pretrain_task.h"
#include "stages/common/superpoint_setup.h"
#include "stages/common/superpixel_pooling.h"

namespace limoe::stages {
namespace {

CmlModelImpl& as_cml(torch::nn::Module& model) {
  auto* m = dynamic_cast<CmlModelImpl*>(&model);
  if (!m) throw std::runtime_error("cml: the model is not a CmlModel");
  return *m;
}

backbones::BackboneInput input_of(const data::Batch& b) { return backbones::BackboneInput::from_batch(b); }

}  // namespace

CmlConfig CmlConfig::read(config::ConfigObject& root) {
  CmlConfig c;
  root.get<std::string>("description", "");
  {
    auto model = root.object("model");
    c.embed_dim = model.get<int64_t>("embed_dim", c.embed_dim);
    if (c.embed_dim < 1) model.fail("embed_dim", "must be >= 1");
    c.experts = read_parts(model, "experts", "use_experts", false, 2, 3);
    {
      auto s = model.object("student");
      c.student.name = s.get<std::string>("name", "student");
      c.student.backbone = s.raw("backbone");
      if (!c.student.backbone.is_object()) s.fail("backbone", "expected a backbone object {\"type\": ...}");
      if (s.has("init_from") && !s.raw("init_from").is_null())
        c.student.init_from = InitFromConfig::read(s.object("init_from"));
      s.finish();
    }
    c.moe = MoELayerOptions(c.embed_dim, static_cast<int64_t>(c.experts.size()));
    if (model.has("moe")) {
      auto m = model.object("moe");
      c.moe = MoELayerOptions::from_config(m, c.embed_dim, static_cast<int64_t>(c.experts.size()));
      m.finish();
    }
    model.finish();
  }
  c.train_data = read_superpoint_train_data(root, ValData::kRefuse, "cml");
  if (root.has("cml")) {
    auto p = root.object("cml");
    read_superpoint_keys(p, c.temperature, c.form, c.pairing, c.superpixel_cache);
    if (p.has("image")) {
      auto im = p.object("image");
      read_image_size(im, c.pairing);
      im.finish();
    }
    c.augment_per_net = p.get<bool>("augment_per_net", c.augment_per_net);
    if (p.has("loadings")) c.loadings = analysis::LoadingBinning::read(p.object("loadings"));
    p.finish();
  }
  c.augment = AugmentConfig::read_section(root);
  return c;
}

std::vector<std::string> CmlConfig::expert_names() const {
  std::vector<std::string> out;
  for (const auto& e : experts) out.push_back(e.name);
  return out;
}

CmlModelImpl::CmlModelImpl(const CmlConfig& cfg, bool load_weights, std::vector<std::string>* log) {
  experts_holder = register_module("experts", std::make_shared<torch::nn::Module>("CmlExperts"));
  for (const auto& part : cfg.experts) {
    EmbeddingNet net(part.backbone, cfg.embed_dim, "model.experts." + part.name);
    experts_holder->register_module(part.name, net.ptr());
    if (load_weights && part.init_from) {
      const std::string s = load_part(*net, *part.init_from, "model.experts." + part.name);
      if (log) log->push_back("expert " + part.name + " from " + part.init_from->path + ": " + s);
    } else if (log) {
      log->push_back("expert " + part.name + ": random weights (no init_from)");
    }
    // Frozen: no gradient ever (eval mode is set by the task every step).
    for (auto& p : net->parameters()) p.set_requires_grad(false);
    experts.push_back(net);
  }
  moe = register_module("moe", MoELayer(cfg.moe));
  student = register_module("student", EmbeddingNet(cfg.student.backbone, cfg.embed_dim, "model.student"));
  if (load_weights && cfg.student.init_from) {
    const std::string s = load_part(*student, *cfg.student.init_from, "model.student");
    if (log) log->push_back("student " + cfg.student.name + " from " + cfg.student.init_from->path + ": " + s);
  }
}

CmlTask::CmlTask(CmlConfig cfg)
    : SuperpointTask(cfg.train_data, cfg.superpixel_cache, cfg.pairing),
      cfg_(std::move(cfg)),
      beam_(make_beam_loading()),
      distance_(make_distance_loading()) {}

analysis::ExpertLoading CmlTask::make_beam_loading() const {
  return analysis::ExpertLoading("beam", analysis::beam_labels(cfg_.loadings.beam), cfg_.expert_names());
}

analysis::ExpertLoading CmlTask::make_distance_loading() const {
  return analysis::ExpertLoading("distance", analysis::distance_labels(cfg_.loadings.distance), cfg_.expert_names());
}

std::shared_ptr<torch::nn::Module> CmlTask::build_model() {
  build_log_.clear();
  return std::make_shared<CmlModelImpl>(cfg_, true, &build_log_);
}

TrainBatch CmlTask::make_batch(const BatchPlan& plan) const {
  const size_t n_nets = cfg_.experts.size() + 1;  // experts, then the student
  std::vector<std::vector<data::Scan>> views(n_nets);
  std::vector<int64_t> counts;
  std::vector<geometry::CameraView> cams;
  std::vector<int64_t> cam_point_offset;
  std::vector<at::Tensor> beams, dists;
  int64_t point_offset = 0;
  for (const auto& ref : plan.items) {
    Rng rng = ref.rng();
    const data::Scan scan = keyed_scan(*data_, ref.index);
    // Views (pairs + cached superpixels) of the unaugmented scan; no image flip (CML uses no image).
    PretrainItem item = make_pretrain_item(scan, cfg_.pairing, 0.0, AugmentConfig::none(), *cache_, rng);
    for (auto& v : item.views) {
      v.image = at::Tensor();
      v.class_mask = at::Tensor();
      counts.push_back(v.num_superpixels);
      cam_point_offset.push_back(point_offset);
      cams.push_back(std::move(v));
    }
    beams.push_back(analysis::beam_bins(item.scan.points, item.scan.ring, cfg_.loadings.beam));
    dists.push_back(analysis::distance_bins(item.scan.points, cfg_.loadings.distance));
    // Augmentation moves points (not their order), so every net's row i is the same point.
    const AugmentParams shared = sample_augment(cfg_.augment, rng);
    for (size_t n = 0; n < n_nets; ++n) {
      const AugmentParams p = cfg_.augment_per_net ? sample_augment(cfg_.augment, rng) : shared;
      data::Scan s = apply_augment(item.scan, p);
      s.cameras.clear();
      views[n].push_back(std::move(s));
    }
    point_offset += item.scan.num_points();
  }
  const GlobalSuperpixels g = global_superpixel_offsets(counts);
  std::vector<at::Tensor> pair_points, pair_ids;
  for (size_t v = 0; v < cams.size(); ++v) {
    const auto& c = cams[v];
    const int64_t w = c.superpixels.size(1);
    pair_points.push_back(c.point_index + cam_point_offset[v]);
    pair_ids.push_back(c.superpixels.reshape({-1}).index_select(0, c.rows * w + c.cols) + g.offsets[v]);
  }
  TrainBatch b;
  b.plan = plan;
  auto inputs = std::make_shared<CmlInputs>();
  for (size_t n = 0; n + 1 < n_nets; ++n) inputs->expert_inputs.push_back(data::collate(std::move(views[n])));
  b.scans = data::collate(std::move(views.back()));
  b.extra = inputs;
  b.tensors["pair_points"] = pair_points.empty() ? at::empty({0}, at::kLong) : at::cat(pair_points);
  b.tensors["pair_ids"] = pair_ids.empty() ? at::empty({0}, at::kLong) : at::cat(pair_ids);
  b.tensors["num_superpixels"] = at::scalar_tensor(g.total(), at::kLong);
  b.tensors["beam_bin"] = at::cat(beams);
  b.tensors["distance_bin"] = at::cat(dists);
  return b;
}

CmlForward CmlTask::forward(CmlModelImpl& m, const TrainBatch& batch) const {
  const auto& t = batch.tensors;
  for (const char* key : {"pair_points", "pair_ids", "num_superpixels"})
    if (!t.count(key)) throw std::runtime_error(std::string("cml: batch lacks \"") + key + "\"");
  const auto inputs = std::any_cast<std::shared_ptr<CmlInputs>>(batch.extra);
  if (inputs->expert_inputs.size() != m.experts.size())
    throw std::runtime_error("cml: the batch has " + std::to_string(inputs->expert_inputs.size()) +
                             " expert views, the model " + std::to_string(m.experts.size()) + " experts");
  CmlForward f;
  {
    // Frozen experts: no graph. Each brings its embeddings to the points (Voxel2Point for voxel
    // nets, FRNet's per-point output for the range view).
    torch::NoGradGuard no_grad;
    for (size_t e = 0; e < m.experts.size(); ++e)
      f.expert_feats.push_back(m.experts[e]->forward(input_of(inputs->expert_inputs[e])).to_points());
  }
  const MoEOutput mix = m.moe->forward(f.expert_feats);
  f.gates = mix.gates.detach();
  const ExpertRows s = m.student->forward(input_of(batch.scans));

  const at::Tensor& pair_points = t.at("pair_points");
  const at::Tensor& pair_ids = t.at("pair_ids");
  const int64_t total = t.at("num_superpixels").item<int64_t>();
  // Superpoint embeddings: mean over each superpixel's paired points (a voxel counts once per
  // paired point, as stage 1); keep the superpixels that own at least one pair.
  const torch::Tensor k_student_all = ops::segment_mean(s.feats.index_select(0, s.rows_of(pair_points)), pair_ids, total);
  const torch::Tensor k_moe_all = ops::segment_mean(mix.fused.index_select(0, pair_points), pair_ids, total);
  const at::Tensor kept = at::nonzero(at::bincount(pair_ids, {}, total) > 0).reshape({-1});
  f.k_student = k_student_all.index_select(0, kept);
  f.k_moe = k_moe_all.index_select(0, kept);
  f.kept = kept.size(0);
  // Paper eq. 6: student superpoints k^l against the mixture's k^moe over the batch's superpoints.
  f.loss = losses::contrastive_loss(f.k_student, f.k_moe, cfg_.temperature, cfg_.form);
  return f;
}

LossDict CmlTask::compute_loss(torch::nn::Module& model, const TrainBatch& batch) {
  CmlModelImpl& m = as_cml(model);
  const CmlForward f = forward(m, batch);
  if (batch.tensors.count("beam_bin")) beam_.add(f.gates, batch.tensors.at("beam_bin"));
  if (batch.tensors.count("distance_bin")) distance_.add(f.gates, batch.tensors.at("distance_bin"));
  LossDict d;
  d["loss"] = f.loss;
  d["kept_superpixels"] = torch::scalar_tensor(static_cast<double>(f.kept), torch::kDouble);
  const at::Tensor mean_gates = f.gates.mean(0);
  for (size_t e = 0; e < cfg_.experts.size(); ++e)
    d["gate_" + cfg_.experts[e].name] = mean_gates[static_cast<int64_t>(e)].to(torch::kDouble);
  return d;
}

NamedParameters CmlTask::trainable_parameters(torch::nn::Module& model) const {
  return trainable_parameters_except(model, "experts.");
}

void CmlTask::set_train_mode(torch::nn::Module& model) {
  model.train();
  // Frozen experts keep their stage-1 BN statistics and no dropout.
  for (auto& e : as_cml(model).experts) e->eval();
}

void CmlTask::measure_loadings(CmlModelImpl& m, const DataSource& source, int64_t max_scans,
                               analysis::ExpertLoading& beam, analysis::ExpertLoading& distance) const {
  for_each_scan_in_eval_mode(m, source, max_scans, [&](const data::Scan& scan) {
    const at::Tensor bb = analysis::beam_bins(scan.points, scan.ring, cfg_.loadings.beam);
    const at::Tensor db = analysis::distance_bins(scan.points, cfg_.loadings.distance);
    const data::Batch one = data::collate({scan});
    std::vector<torch::Tensor> feats;
    for (auto& e : m.experts) feats.push_back(e->forward(input_of(one)).to_points());
    const MoEOutput mix = m.moe->forward(feats);
    beam.add(mix.gates, bb);
    distance.add(mix.gates, db);
  });
}

void CmlLoadingHook::after_train(Trainer& t) {
  // Sum over ranks (average x world size), then the lead writes.
  for (analysis::ExpertLoading* l : {&task_.beam_loading(), &task_.distance_loading()}) {
    std::vector<double> v = t.distributed().average(l->flat());
    for (double& x : v) x *= t.distributed().world_size();
    l->set_flat(v);
  }
  if (!t.is_lead()) return;
  const std::string dir = (std::filesystem::path(t.options().work_dir) / "loadings").string();
  analysis::write_loading(task_.beam_loading(), dir, "cml_beam", "CML expert loadings by beam (training gates)");
  analysis::write_loading(task_.distance_loading(), dir, "cml_distance",
                          "CML expert loadings by distance to the ego, m (training gates)");
  t.log("expert loadings: " + dir + "/cml_{beam,distance}.{csv,png}");
}

}  // namespace limoe::stages

// SuperFlow items, their batch and the forward: key frame, neighbours and dense cloud together.
#include "stages/pretrain/superflow_batch.h"

#include <algorithm>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "stages/common/superpixel_pooling.h"
#include "stages/common/superpoint_setup.h"
#include "stages/pretrain/view_consistent_superpixels.h"

namespace limoe::stages {
namespace {

const char* const kFramePrefixes[3] = {"", "prev.", "next."};

data::Scan dataset_scan(const data::Dataset& ds, size_t row) {
  data::Scan s = ds.get(row);
  if (s.id.empty()) s.id = ds.id(row);
  return s;
}

// Global id offsets of one key-frame block: per scan for class masks, per view for SLIC.
std::vector<int64_t> block_offsets(const std::vector<const PretrainItem*>& frames, SuperpixelSource source,
                                   int64_t* total) {
  std::vector<int64_t> per_scan_views, counts;
  int64_t ids_per_scan = 1;
  for (const PretrainItem* f : frames) {
    per_scan_views.push_back(static_cast<int64_t>(f->views.size()));
    for (const auto& v : f->views) {
      counts.push_back(v.num_superpixels);
      ids_per_scan = std::max(ids_per_scan, v.num_superpixels);
    }
  }
  if (source == SuperpixelSource::kClassMask) {
    *total = ids_per_scan * static_cast<int64_t>(frames.size());
    return view_consistent_offsets(per_scan_views, ids_per_scan);
  }
  const GlobalSuperpixels g = global_superpixel_offsets(counts);
  *total = g.total();
  return {g.offsets.begin(), g.offsets.end() - 1};
}

at::Tensor cat_or_empty(const std::vector<at::Tensor>& parts) {
  return parts.empty() ? at::empty({0}, at::kLong) : at::cat(parts);
}

// The superpixel id under each pair of a view (rows/cols at the network size).
at::Tensor ids_under(const geometry::CameraView& ids_view, const at::Tensor& rows, const at::Tensor& cols) {
  const int64_t w = ids_view.superpixels.size(1);
  return ids_view.superpixels.reshape({-1}).index_select(0, rows * w + cols);
}

}  // namespace

SuperflowItem make_superflow_item(const DataSource& data, int64_t index, const PretrainConfig& cfg,
                                  SuperpixelCache& cache, Rng& rng) {
  const data::Dataset& ds = data.dataset();
  const size_t row = data.row(index);
  const int64_t num_classes = data.label_map().num_classes();
  const SuperflowConfig& sf = cfg.superflow;
  const data::Scan key = keyed_scan(data, index);
  SuperflowItem item;
  std::vector<bool> flipped;
  item.key = make_frame_item(key, cfg.pairing, cfg.image_flip, cfg.augment, sf.superpixels, num_classes, cache, rng,
                             &flipped);
  if (sf.uses_neighbours()) {
    for (const int64_t step : {-sf.frame_step, sf.frame_step}) {
      const std::optional<size_t> other = ds.neighbour(row, step);
      item.neighbours_found += other.has_value();
      const data::Scan scan = other ? dataset_scan(ds, *other) : key;
      item.neighbours.push_back(
          make_frame_item(scan, cfg.pairing, cfg.image_flip, cfg.augment, sf.superpixels, num_classes, cache, rng));
    }
  }
  const data::MultiSweep dense = ds.sweeps(row, sf.sweeps);
  item.sweeps_used = dense.sweeps_used;
  for (size_t v = 0; v < key.cameras.size(); ++v) {
    geometry::CameraView pairs;
    geometry::set_view_pairs(pairs, dense.points, key.cameras[v], cfg.pairing);
    if (flipped[v]) pairs.cols = (cfg.pairing.width - 1) - pairs.cols;  // the key view's mirror
    item.dense_pairs.push_back(std::move(pairs));
  }
  data::Scan cloud;
  cloud.points = dense.points;
  cloud.id = key.id;
  cloud.source = key.source + " (dense: +" + std::to_string(dense.sweeps_used) + " sweeps)";
  item.dense = augment_scan(cloud, cfg.augment, rng);
  return item;
}

TrainBatch collate_superflow(std::vector<SuperflowItem> items, SuperpixelSource source, bool with_neighbours) {
  TrainBatch b;
  const size_t blocks = with_neighbours ? 3 : 1;
  std::vector<std::vector<const PretrainItem*>> frames(blocks);
  for (const auto& it : items) {
    if (with_neighbours && it.neighbours.size() != 2)
      throw std::logic_error("collate_superflow: an item lacks its two neighbours");
    frames[0].push_back(&it.key);
    for (size_t f = 1; f < blocks; ++f) frames[f].push_back(&it.neighbours[f - 1]);
  }
  // Point rows of every cloud in the combined batch: the blocks in order, then the dense clouds.
  std::vector<std::vector<int64_t>> first_row(blocks + 1);
  int64_t rows = 0;
  for (size_t f = 0; f < blocks; ++f)
    for (const PretrainItem* p : frames[f]) {
      first_row[f].push_back(rows);
      rows += p->scan.num_points();
    }
  for (const auto& it : items) {
    first_row[blocks].push_back(rows);
    rows += it.dense.num_points();
  }
  std::vector<int64_t> key_offsets;
  for (size_t f = 0; f < blocks; ++f) {
    int64_t total = 0;
    const std::vector<int64_t> offsets = block_offsets(frames[f], source, &total);
    if (f == 0) key_offsets = offsets;
    std::vector<at::Tensor> images, pixel_ids, pair_points, pair_ids;
    size_t view = 0;
    for (size_t s = 0; s < frames[f].size(); ++s)
      for (const auto& v : frames[f][s]->views) {
        const int64_t off = offsets[view++];
        images.push_back(v.image);
        pixel_ids.push_back(v.superpixels + off);
        pair_points.push_back(v.point_index + first_row[f][s]);
        pair_ids.push_back(ids_under(v, v.rows, v.cols) + off);
      }
    const std::string p = kFramePrefixes[f];
    b.tensors[p + "images"] = at::stack(images);
    b.tensors[p + "pixel_ids"] = at::stack(pixel_ids);
    b.tensors[p + "pair_points"] = cat_or_empty(pair_points);
    b.tensors[p + "pair_ids"] = cat_or_empty(pair_ids);
    b.tensors[p + "num_superpixels"] = at::scalar_tensor(total, at::kLong);
  }
  std::vector<at::Tensor> dense_points, dense_ids;
  int64_t sweeps = 0, dense_count = 0, found = 0;
  size_t view = 0;
  for (size_t s = 0; s < items.size(); ++s) {
    const SuperflowItem& it = items[s];
    for (size_t v = 0; v < it.dense_pairs.size(); ++v) {
      const auto& pairs = it.dense_pairs[v];
      dense_points.push_back(pairs.point_index + first_row[blocks][s]);
      dense_ids.push_back(ids_under(it.key.views[v], pairs.rows, pairs.cols) + key_offsets[view++]);
    }
    sweeps += it.sweeps_used;
    dense_count += it.dense.num_points();
    found += it.neighbours_found;
  }
  b.tensors["dense.pair_points"] = cat_or_empty(dense_points);
  b.tensors["dense.pair_ids"] = cat_or_empty(dense_ids);
  b.tensors["sweeps_used"] = at::scalar_tensor(sweeps, at::kLong);
  b.tensors["dense_points"] = at::scalar_tensor(dense_count, at::kLong);
  b.tensors["neighbours_found"] = at::scalar_tensor(found, at::kLong);
  std::vector<data::Scan> scans;
  for (size_t f = 0; f < blocks; ++f)
    for (auto& it : items) {
      PretrainItem& p = f == 0 ? it.key : it.neighbours[f - 1];
      scans.push_back(std::move(p.scan));
    }
  for (auto& it : items) scans.push_back(std::move(it.dense));
  b.scans = data::collate(std::move(scans));
  return b;
}

SuperflowForward superflow_forward(PretrainModelImpl& m, const TrainBatch& batch, const PretrainConfig& cfg) {
  const auto& t = batch.tensors;
  auto tensor = [&t](const std::string& key) -> const at::Tensor& {
    auto it = t.find(key);
    if (it == t.end()) throw std::runtime_error("pretrain (superflow): batch lacks \"" + key + "\"");
    return it->second;
  };
  const size_t blocks = t.count("prev.images") ? 3 : 1;
  const backbones::BackboneOutput out = m.backbone->forward(backbones::BackboneInput::from_batch(batch.scans));
  const bool voxels = out.voxel_feats.defined() && out.point_to_voxel.defined();
  // Voxel nets embed voxels (pairs reach them through their point's voxel), FRNet points.
  const torch::Tensor feats = m.head_3d->forward(voxels ? out.voxel_feats : out.point_feats);
  auto rows_of = [&](const at::Tensor& pair_points) {
    return voxels ? out.point_to_voxel.index_select(0, pair_points) : pair_points;
  };
  std::vector<at::Tensor> images;
  for (size_t f = 0; f < blocks; ++f) images.push_back(tensor(std::string(kFramePrefixes[f]) + "images"));
  torch::Tensor img_feats;
  {
    torch::NoGradGuard no_grad;
    img_feats = m.image_encoder->forward(at::cat(images));
  }
  std::vector<at::Tensor> spatial;
  std::vector<losses::Superpoints> frames;
  at::Tensor key_q_all;
  int64_t first_view = 0, kept = 0;
  for (size_t f = 0; f < blocks; ++f) {
    const std::string p = kFramePrefixes[f];
    const int64_t views = images[f].size(0);
    const torch::Tensor q_all = m.head_2d->pool(img_feats.narrow(0, first_view, views), tensor(p + "pixel_ids"),
                                                tensor(p + "num_superpixels").item<int64_t>());
    first_view += views;
    const PooledSuperpixels pooled =
        pool_superpixels(feats, rows_of(tensor(p + "pair_points")), tensor(p + "pair_ids"), q_all);
    spatial.push_back(losses::contrastive_loss(pooled.k, pooled.q, cfg.temperature, cfg.form));
    frames.push_back({pooled.k, pooled.kept});
    if (f == 0) {
      key_q_all = q_all;
      kept = pooled.kept.size(0);
    }
  }
  // The dense cloud's superpoints over the key frame's superpixels (its q is not used).
  const PooledSuperpixels dense =
      pool_superpixels(feats, rows_of(tensor("dense.pair_points")), tensor("dense.pair_ids"), key_q_all);
  const at::Tensor d2s =
      losses::d2s_consistency_loss(frames[0], {dense.k, dense.kept}, cfg.temperature, cfg.form);
  const std::vector<losses::Superpoints> neighbours(frames.begin() + 1, frames.end());
  const at::Tensor temporal = losses::temporal_contrastive_loss(frames[0], neighbours, cfg.temperature, cfg.form);
  SuperflowForward r;
  r.losses = losses::superflow_total(spatial, d2s, temporal, cfg.superflow.weights);
  r.kept = kept;
  r.dense_points = tensor("dense_points").item<int64_t>();
  r.sweeps_used = tensor("sweeps_used").item<int64_t>();
  return r;
}

std::vector<std::string> superflow_data_report(const DataSource& data, const SuperflowConfig& cfg) {
  const data::Dataset& ds = data.dataset();
  const int64_t probe = std::min<int64_t>(4, data.size());
  int64_t most_sweeps = 0, neighbours = 0;
  for (int64_t i = 0; i < probe; ++i) {
    const size_t row = data.row(i);
    most_sweeps = std::max(most_sweeps, ds.sweeps(row, cfg.sweeps).sweeps_used);
    if (cfg.uses_neighbours())
      neighbours += ds.neighbour(row, -cfg.frame_step).has_value() + ds.neighbour(row, cfg.frame_step).has_value();
  }
  std::vector<std::string> lines;
  std::ostringstream terms;
  terms << "superflow: loss = " << cfg.weights.spatial << " spatial + " << cfg.weights.d2s
        << " d2s (dense: key sweep + up to " << cfg.sweeps << " earlier) + " << cfg.weights.temporal
        << " temporal (neighbours +-" << cfg.frame_step << "), superpixels "
        << (cfg.superpixels == SuperpixelSource::kClassMask ? "class_mask (view-consistent)" : "slic");
  lines.push_back(terms.str());
  lines.push_back("superflow: first " + std::to_string(probe) + " scans: up to " + std::to_string(most_sweeps) +
                  " earlier sweeps found, " + std::to_string(neighbours) + " neighbour frames");
  if (cfg.sweeps > 0 && most_sweeps == 0)
    lines.push_back("warning: " + data.config().spec.root + ": no earlier LiDAR sweep found for the first scans; "
                    "the D2S term compares each key sweep with itself under another augmentation");
  if (cfg.uses_neighbours() && neighbours == 0)
    lines.push_back("warning: " + data.config().spec.root + ": the first scans have no neighbouring key frame; "
                    "the key frame stands in and the temporal term compares it with itself");
  return lines;
}

}  // namespace limoe::stages

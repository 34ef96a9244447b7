// write_similarity_maps: read the scan, choose the query, then per checkpoint and feature set:
// features -> cosine similarity -> BEV / range / image pictures; an index of what was written.
#include "stages/analysis/similarity_maps.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <limits>
#include <stdexcept>

#include "limoe/data/dataset.h"
#include "limoe/data/image_io.h"
#include "limoe/data/scan_file.h"
#include "limoe/geometry/image_pairing.h"
#include "limoe/io/atomic_file.h"
#include "limoe/viz/colormap.h"
#include "stages/analysis/feature_sources.h"

namespace limoe::stages::analysis {
namespace {
namespace fs = std::filesystem;

bool has_dataset_tables(const fs::path& p) {
  if (fs::is_directory(p / "sequences")) return true;
  for (const auto& e : fs::directory_iterator(p))
    if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) return true;
  return false;
}

// Camera names as file-name parts: letters, digits, '-' and '_' kept, anything else '_'.
std::string file_part(const std::string& s) {
  std::string out = s;
  for (char& c : out)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  return out;
}

nlohmann::json similarity_stats(const at::Tensor& sim, int64_t query) {
  nlohmann::json j = {{"min", sim.min().item<double>()}, {"mean", sim.mean().item<double>()}, {"max", sim.max().item<double>()}};
  if (query >= 0) j["query"] = sim[query].item<double>();
  return j;
}

std::pair<double, double> colour_span(const at::Tensor& sim, bool stretch) {
  if (!stretch) return {-1.0, 1.0};
  const at::Tensor v = sim.reshape({-1}).to(at::kDouble);
  const double lo = at::quantile(v, 0.02).item<double>(), hi = at::quantile(v, 0.98).item<double>();
  return hi > lo ? std::make_pair(lo, hi) : std::make_pair(-1.0, 1.0);
}

// The camera picture: viridis of each pixel's similarity over the grey (denormalised) image.
at::Tensor image_picture(const geometry::CameraView& view, const geometry::PairingOptions& pairing, const at::Tensor& sim,
                         bool stretch) {
  const auto [lo, hi] = colour_span(sim, stretch);
  const int64_t h = sim.size(0), w = sim.size(1);
  const at::Tensor heat = viz::scalar_colours(sim.reshape({-1}), lo, hi).to(at::kFloat).view({h, w, 3});
  const at::Tensor mean = at::tensor(std::vector<float>(pairing.mean.begin(), pairing.mean.end())).view({3, 1, 1});
  const at::Tensor sd = at::tensor(std::vector<float>(pairing.stddev.begin(), pairing.stddev.end())).view({3, 1, 1});
  const at::Tensor rgb = ((view.image * sd + mean) * 255.0).clamp(0, 255);  // [3, h, w]
  const at::Tensor grey = rgb.mean(0).unsqueeze(2);                         // [h, w, 1]
  return (0.7 * heat + 0.3 * grey).round().clamp(0, 255).to(at::kByte).contiguous();
}

struct Writer {
  const SimilarityOptions& o;
  std::vector<std::string> files;

  std::string png(const std::string& name, const at::Tensor& image) {
    const std::string path = (fs::path(o.out_dir) / name).string();
    data::write_image_png(path, image);
    files.push_back(path);
    return name;
  }
};

}  // namespace

QueryChoice choose_query(const data::Scan& scan, int64_t query, const std::optional<std::array<double, 3>>& xyz) {
  const int64_t n = scan.num_points();
  if (n == 0) throw std::runtime_error(scan.source + ": the scan has no points; nothing to query");
  if (query >= 0) {
    if (query >= n)
      throw std::invalid_argument("--query " + std::to_string(query) + ": the scan " + scan.source + " has " +
                                  std::to_string(n) + " points (rows 0 to " + std::to_string(n - 1) + ")");
    return {query, "--query"};
  }
  const at::Tensor p = scan.points.slice(1, 0, 3).to(at::kDouble);
  if (xyz) {
    const at::Tensor target = at::tensor({(*xyz)[0], (*xyz)[1], (*xyz)[2]}, at::kDouble);
    return {(p - target).pow(2).sum(1).argmin().item<int64_t>(), "--query-xyz"};
  }
  for (const data::Camera& cam : scan.cameras) {
    if (cam.width < 1 || cam.height < 1) continue;
    geometry::PairingOptions full;  // pixels at the camera's own size
    full.height = cam.height;
    full.width = cam.width;
    full.compute_superpixels = false;
    geometry::CameraView view;
    geometry::set_view_pairs(view, scan.points, cam, full);
    if (view.point_index.numel() == 0) continue;
    const at::Tensor d2 = (view.rows.to(at::kDouble) - 0.5 * static_cast<double>(cam.height)).pow(2) +
                          (view.cols.to(at::kDouble) - 0.5 * static_cast<double>(cam.width)).pow(2);
    // argmin takes the first of equal distances; pairs are in point order, so the lowest row wins.
    return {view.point_index[d2.argmin().item<int64_t>()].item<int64_t>(), "camera centre " + cam.name};
  }
  const at::Tensor ahead = at::tensor({10.0, 0.0, 0.0}, at::kDouble);
  return {(p - ahead).pow(2).sum(1).argmin().item<int64_t>(), "nearest (10, 0, 0)"};
}

data::Scan read_similarity_scan(const SimilarityOptions& o) {
  const fs::path in(o.input);
  if (o.input.empty()) throw std::invalid_argument("analyze --similarity: --input (a scan file, folder or dataset root) is required");
  if (!fs::exists(in)) throw std::invalid_argument("--input " + o.input + ": no such scan file or folder");
  if (o.scan < 0) throw std::invalid_argument("--scan " + std::to_string(o.scan) + ": expected >= 0");
  if (fs::is_directory(in) && has_dataset_tables(in)) {
    data::DatasetSpec spec;
    spec.root = o.input;
    spec.load_labels = false;
    spec.label_map = o.label_map;
    const std::unique_ptr<data::Dataset> ds = data::open_dataset(spec);
    size_t i = static_cast<size_t>(o.scan);
    if (!o.scan_id.empty()) {
      const std::vector<std::string> ids = ds->ids();
      const auto it = std::find(ids.begin(), ids.end(), o.scan_id);
      if (it == ids.end()) throw std::invalid_argument("--scan-id " + o.scan_id + ": not a scan of " + o.input);
      i = static_cast<size_t>(it - ids.begin());
    }
    if (i >= ds->size())
      throw std::invalid_argument("--scan " + std::to_string(i) + ": " + o.input + " holds " + std::to_string(ds->size()) +
                                  " scans");
    return ds->get(i);
  }
  std::vector<fs::path> files;
  if (fs::is_directory(in)) {
    for (const auto& e : fs::directory_iterator(in))
      if (e.is_regular_file() && data::is_scan_file_name(e.path().string())) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw std::invalid_argument("--input " + o.input + ": no scan files (*.bin, *.pcd.bin, *.pcd, *.ply, *.npy) in this folder");
  } else {
    if (!data::is_scan_file_name(o.input))
      throw std::invalid_argument("--input " + o.input + ": not a scan file (*.bin, *.pcd.bin, *.pcd, *.ply or *.npy)");
    files.push_back(in);
  }
  size_t i = static_cast<size_t>(o.scan);
  if (!o.scan_id.empty()) {
    const auto it = std::find_if(files.begin(), files.end(),
                                 [&](const fs::path& f) { return data::scan_file_stem(f.string()) == o.scan_id; });
    if (it == files.end()) throw std::invalid_argument("--scan-id " + o.scan_id + ": no such scan file in " + o.input);
    i = static_cast<size_t>(it - files.begin());
  }
  if (i >= files.size())
    throw std::invalid_argument("--scan " + std::to_string(i) + ": " + o.input + " holds " + std::to_string(files.size()) +
                                " scan files");
  data::Scan s = data::read_scan_file(files[i].string());
  s.id = data::scan_file_stem(files[i].string());
  return s;
}

SimilarityResult write_similarity_maps(const SimilarityOptions& o) {
  if (o.checkpoints.empty()) throw std::invalid_argument("analyze --similarity: give at least one --checkpoint");
  if (o.out_dir.empty()) throw std::invalid_argument("analyze --similarity: --out is empty");
  // Every checkpoint is read before anything is written: a bad one fails the call up front.
  std::vector<FeatureCheckpoint> checkpoints;
  for (const std::string& c : o.checkpoints) checkpoints.push_back(load_feature_checkpoint(c));
  const std::shared_ptr<ImageTeacher> cli_teacher = o.image_encoder.empty() ? nullptr : load_image_teacher(o.image_encoder);

  const data::Scan scan = read_similarity_scan(o);
  data::validate_scan(scan, std::numeric_limits<int32_t>::max());
  std::vector<const data::Camera*> cameras;
  for (const data::Camera& c : scan.cameras)
    if (c.image.defined()) cameras.push_back(&c);
  if (cli_teacher && cameras.empty())
    throw std::invalid_argument("--image-encoder " + o.image_encoder + ": the scan " + scan.source +
                                " has no camera images (scan files carry none; give a dataset root with its cameras)");
  const QueryChoice q = choose_query(scan, o.query, o.query_xyz);
  const at::Tensor qp = scan.points[q.index];

  fs::create_directories(o.out_dir);
  Writer w{o, {}};
  data::Scan lidar_only = scan;
  lidar_only.cameras.clear();
  const backbones::BackboneInput input = backbones::BackboneInput::from_batch(data::collate({lidar_only}));
  nlohmann::json entries = nlohmann::json::array();
  int64_t qrow = 0, qcol = 0;
  const bool q_in_bev = viz::bev_pixel(qp[0].item<double>(), qp[1].item<double>(), o.bev, qrow, qcol);
  int64_t rrow = 0, rcol = 0;
  viz::range_image_pixel(qp[0].item<double>(), qp[1].item<double>(), qp[2].item<double>(), o.range, rrow, rcol);

  for (size_t k = 0; k < checkpoints.size(); ++k) {
    const FeatureCheckpoint& fc = checkpoints[k];
    nlohmann::json sources = nlohmann::json::array();
    for (const FeatureSource& src : fc.sources) {
      const at::Tensor feats = src.point_features(input);
      if (!feats.defined() || feats.dim() != 2 || feats.size(0) != scan.num_points())
        throw std::runtime_error(fc.path + ": " + src.name + " gave " + (feats.defined() ? std::to_string(feats.size(0)) : "no") +
                                 " feature rows for " + std::to_string(scan.num_points()) + " points");
      const at::Tensor sim = cosine_similarity_to(feats, q.index);
      const std::string stem = std::to_string(k + 1) + "-" + src.name;
      const auto [lo, hi] = colour_span(sim, o.stretch);
      const at::Tensor colours = viz::scalar_colours(sim, lo, hi);
      at::Tensor bev = viz::render_bev(scan.points, colours, o.bev);
      if (q_in_bev) viz::mark_pixel(bev, qrow, qcol, 4, viz::kMarkerRed);
      at::Tensor range = viz::render_range_image(scan.points, colours, o.range);
      viz::mark_pixel(range, rrow, rcol, 3, viz::kMarkerRed);
      nlohmann::json e = {{"name", src.name},
                          {"net", src.net},
                          {"features", src.features},
                          {"feature_dim", feats.size(1)},
                          {"similarity", similarity_stats(sim, q.index)},
                          {"colour_span", {lo, hi}},
                          {"bev", w.png(stem + "_bev.png", bev)},
                          {"range", w.png(stem + "_range.png", range)}};
      // Pixels: a teacher in the same space (stage 1's own, else --image-encoder for embeddings).
      const std::shared_ptr<ImageTeacher> teacher =
          src.teacher ? src.teacher : (src.features == "embedding" ? cli_teacher : nullptr);
      nlohmann::json images = nlohmann::json::object();
      if (!teacher) {
        e["images_note"] = src.features == "embedding" ? "no 2D teacher (pass --image-encoder <stage-1 checkpoint>)"
                                                       : "backbone features share no space with an image encoder";
      } else if (cameras.empty()) {
        e["images_note"] = "the scan has no camera images";
      } else {
        if (teacher->dim != feats.size(1))
          throw std::invalid_argument("--image-encoder " + teacher->path + ": its 2D head gives " + std::to_string(teacher->dim) +
                                      "-D pixel features but " + fc.path + " (" + src.name + ") gives " +
                                      std::to_string(feats.size(1)) + "-D point features");
        for (const data::Camera* cam : cameras) {
          const geometry::CameraView view = geometry::make_camera_view(scan, *cam, teacher->pairing);
          const at::Tensor pix = teacher->pixel_features(view.image.unsqueeze(0))[0];  // [D, h, w]
          const at::Tensor isim = cosine_similarity_to_vector(pix, feats[q.index]);
          at::Tensor pic = image_picture(view, teacher->pairing, isim, o.stretch);
          const at::Tensor hit = (view.point_index == q.index).nonzero();
          if (hit.numel() > 0) {
            const int64_t m = hit[0][0].item<int64_t>();
            viz::mark_pixel(pic, view.rows[m].item<int64_t>(), view.cols[m].item<int64_t>(), 4, viz::kMarkerRed);
          }
          images[cam->name] = {{"file", w.png(stem + "_image_" + file_part(cam->name) + ".png", pic)},
                               {"query_visible", hit.numel() > 0},
                               {"similarity", similarity_stats(isim, -1)}};
        }
        e["teacher"] = teacher->path;
      }
      e["images"] = images;
      sources.push_back(e);
    }
    entries.push_back({{"checkpoint", fc.path}, {"stage", fc.stage}, {"step", fc.step}, {"sources", sources}});
  }

  SimilarityResult r;
  r.index = {{"scan", {{"source", scan.source}, {"id", scan.id}, {"points", scan.num_points()}}},
             {"query", {{"index", q.index}, {"rule", q.rule},
                        {"xyz", {qp[0].item<double>(), qp[1].item<double>(), qp[2].item<double>()}}}},
             {"colormap", "viridis (5 control points, limoe/viz/colormap.h)"},
             {"bev", {{"range_m", o.bev.range}, {"resolution_m", o.bev.resolution}}},
             {"range_image", {{"height", o.range.height}, {"width", o.range.width}, {"fov_up", o.range.fov_up},
                              {"fov_down", o.range.fov_down}, {"row_scale", o.range.row_scale}}},
             {"checkpoints", entries}};
  std::ostringstream md;
  md << "# Feature similarity to point " << q.index << " (" << q.rule << ") of " << scan.source << "\n\n"
     << "| # | checkpoint | stage | features | sim min / mean / max | BEV | range | images |\n|---|---|---|---|---|---|---|---|\n";
  for (size_t k = 0; k < entries.size(); ++k)
    for (const auto& s : entries[k]["sources"]) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "%.3f / %.3f / %.3f", s["similarity"]["min"].get<double>(),
                    s["similarity"]["mean"].get<double>(), s["similarity"]["max"].get<double>());
      std::string imgs;
      for (const auto& [cam, v] : s["images"].items()) imgs += (imgs.empty() ? "" : ", ") + v["file"].get<std::string>();
      if (imgs.empty()) imgs = s.value("images_note", std::string("-"));
      md << "| " << k + 1 << " | " << entries[k]["checkpoint"].get<std::string>() << " | " << entries[k]["stage"].get<std::string>()
         << " | " << s["name"].get<std::string>() << " (" << s["features"].get<std::string>() << ") | " << buf << " | "
         << s["bev"].get<std::string>() << " | " << s["range"].get<std::string>() << " | " << imgs << " |\n";
    }
  const std::string json_path = (fs::path(o.out_dir) / "similarity.json").string();
  const std::string md_path = (fs::path(o.out_dir) / "similarity.md").string();
  io::write_text_atomically(json_path, r.index.dump(2) + "\n");
  io::write_text_atomically(md_path, md.str());
  r.files = std::move(w.files);
  r.files.push_back(json_path);
  r.files.push_back(md_path);
  return r;
}

}  // namespace limoe::stages::analysis

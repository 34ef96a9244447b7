// Binning of points, the ExpertLoading accumulator, its CSV and its OpenCV bar chart.
#include "stages/common/expert_loading.h"

#include <ATen/ATen.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::stages::analysis {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string number(double v) {
  if (std::isnan(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string edge_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// BGR colours: the paper's green (range), red (voxel), blue (point), then a palette.
cv::Scalar expert_colour(const std::string& name, size_t index) {
  if (name.find("range") != std::string::npos) return {80, 175, 76};
  if (name.find("voxel") != std::string::npos) return {60, 60, 220};
  if (name.find("point") != std::string::npos) return {210, 120, 40};
  static const cv::Scalar palette[] = {{0, 150, 230}, {150, 80, 160}, {120, 120, 120}, {40, 180, 180}};
  return palette[index % 4];
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.4, cv::Scalar colour = {30, 30, 30}) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

int text_width(const std::string& s, double scale = 0.4) {
  int base = 0;
  return cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base).width;
}

}  // namespace

BeamBinning BeamBinning::read(config::ConfigObject obj) {
  BeamBinning b;
  b.source = obj.get<std::string>("source", b.source);
  b.beams = obj.get<int64_t>("beams", b.beams);
  b.fov_up = obj.get<double>("fov_up", b.fov_up);
  b.fov_down = obj.get<double>("fov_down", b.fov_down);
  if (b.source != "auto" && b.source != "ring" && b.source != "elevation")
    obj.fail("source", "must be auto, ring or elevation, got \"" + b.source + "\"");
  if (b.beams < 2) obj.fail("beams", "must be >= 2");
  if (!(b.fov_up > b.fov_down)) obj.fail("fov_up", "must be above fov_down");
  obj.finish();
  return b;
}

at::Tensor beam_bins(const at::Tensor& points, const at::Tensor& ring, const BeamBinning& b) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "beam_bins: points must be [N, >=3], got ", points.sizes());
  const bool use_ring = b.source == "ring" || (b.source == "auto" && ring.defined());
  if (use_ring) {
    TORCH_CHECK(ring.defined(), "beam_bins: source \"ring\" but the scan has no ring column");
    TORCH_CHECK(ring.dim() == 1 && ring.size(0) == points.size(0), "beam_bins: ring must be [", points.size(0),
                "], got ", ring.sizes());
    return ring.to(at::kLong).clamp(0, b.beams - 1);
  }
  const at::Tensor p = points.slice(1, 0, 3).to(at::kDouble);
  const at::Tensor d = p.norm(2, 1).clamp_min(1e-9);
  const at::Tensor pitch = at::asin((p.select(1, 2) / d).clamp(-1.0, 1.0)) * (180.0 / kPi);
  const double step = (b.fov_up - b.fov_down) / static_cast<double>(b.beams - 1);
  return at::round((pitch - b.fov_down) / step).clamp(0, static_cast<double>(b.beams - 1)).to(at::kLong);
}

std::vector<std::string> beam_labels(const BeamBinning& b) {
  std::vector<std::string> out;
  for (int64_t i = 0; i < b.beams; ++i) out.push_back(std::to_string(i));
  return out;
}

DistanceBinning DistanceBinning::read(config::ConfigObject obj) {
  DistanceBinning d;
  d.edges = obj.get<std::vector<double>>("edges", d.edges);
  if (d.edges.empty()) obj.fail("edges", "needs at least one edge");
  for (size_t i = 1; i < d.edges.size(); ++i)
    if (!(d.edges[i] > d.edges[i - 1])) obj.fail("edges", "must be strictly ascending");
  if (d.edges[0] < 0) obj.fail("edges", "must be >= 0");
  obj.finish();
  return d;
}

at::Tensor distance_bins(const at::Tensor& points, const DistanceBinning& d) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 2, "distance_bins: points must be [N, >=2], got ", points.sizes());
  TORCH_CHECK(!d.edges.empty(), "distance_bins: no edges");
  const at::Tensor r = points.slice(1, 0, 2).to(at::kDouble).norm(2, 1);
  const at::Tensor edges = at::tensor(d.edges, at::kDouble);
  // bucketize(right=true): index of the first edge > r, so r in [e_i, e_{i+1}) gives i + 1.
  return at::bucketize(r, edges, /*out_int32=*/false, /*right=*/true) - 1;
}

std::vector<std::string> distance_labels(const DistanceBinning& d) {
  std::vector<std::string> out;
  for (size_t i = 0; i < d.edges.size(); ++i)
    out.push_back(i + 1 < d.edges.size() ? edge_text(d.edges[i]) + "-" + edge_text(d.edges[i + 1])
                                         : edge_text(d.edges[i]) + "+");
  return out;
}

LoadingBinning LoadingBinning::read(config::ConfigObject obj) {
  LoadingBinning l;
  if (obj.has("beam")) l.beam = BeamBinning::read(obj.object("beam"));
  if (obj.has("distance")) l.distance = DistanceBinning::read(obj.object("distance"));
  obj.finish();
  return l;
}

ExpertLoading::ExpertLoading(std::string quantity, std::vector<std::string> bin_labels, std::vector<std::string> experts)
    : quantity_(std::move(quantity)), labels_(std::move(bin_labels)), experts_(std::move(experts)) {
  if (labels_.empty()) throw std::invalid_argument("ExpertLoading(" + quantity_ + "): no bins");
  if (experts_.empty()) throw std::invalid_argument("ExpertLoading(" + quantity_ + "): no experts");
  reset();
}

void ExpertLoading::reset() {
  points_.assign(labels_.size(), 0.0);
  sums_.assign(labels_.size() * experts_.size(), 0.0);
}

void ExpertLoading::add(const at::Tensor& gates, const at::Tensor& bins) {
  TORCH_CHECK(gates.dim() == 2 && gates.size(1) == num_experts(), "ExpertLoading.add: gates must be [N, ", num_experts(),
              "], got ", gates.sizes());
  TORCH_CHECK(bins.dim() == 1 && bins.size(0) == gates.size(0), "ExpertLoading.add: bins must be [", gates.size(0),
              "], got ", bins.sizes());
  if (gates.size(0) == 0) return;
  const at::Tensor b = bins.to(at::kLong);
  const at::Tensor keep = (b >= 0).logical_and(b < num_bins());
  const at::Tensor idx = b.masked_select(keep);
  const at::Tensor g = gates.detach().to(at::kDouble).index_select(0, at::nonzero(keep).reshape({-1}));
  const at::Tensor pts = at::zeros({num_bins()}, at::kDouble).index_add_(0, idx, at::ones({idx.size(0)}, at::kDouble));
  const at::Tensor sums = at::zeros({num_bins(), num_experts()}, at::kDouble).index_add_(0, idx, g).contiguous();
  const double* pp = pts.data_ptr<double>();
  const double* sp = sums.data_ptr<double>();
  for (size_t i = 0; i < points_.size(); ++i) points_[i] += pp[i];
  for (size_t i = 0; i < sums_.size(); ++i) sums_[i] += sp[i];
}

void ExpertLoading::merge(const ExpertLoading& o) {
  if (o.labels_ != labels_ || o.experts_ != experts_ || o.quantity_ != quantity_)
    throw std::invalid_argument("ExpertLoading.merge: different bins or experts (" + quantity_ + " vs " + o.quantity_ + ")");
  for (size_t i = 0; i < points_.size(); ++i) points_[i] += o.points_[i];
  for (size_t i = 0; i < sums_.size(); ++i) sums_[i] += o.sums_[i];
}

std::vector<double> ExpertLoading::flat() const {
  std::vector<double> v = points_;
  v.insert(v.end(), sums_.begin(), sums_.end());
  return v;
}

void ExpertLoading::set_flat(const std::vector<double>& v) {
  if (v.size() != points_.size() + sums_.size())
    throw std::invalid_argument("ExpertLoading.set_flat: expected " + std::to_string(points_.size() + sums_.size()) +
                                " values, got " + std::to_string(v.size()));
  std::copy(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(points_.size()), points_.begin());
  std::copy(v.begin() + static_cast<std::ptrdiff_t>(points_.size()), v.end(), sums_.begin());
}

double ExpertLoading::total_points() const {
  double t = 0;
  for (double p : points_) t += p;
  return t;
}

double ExpertLoading::gate_sum(int64_t bin, int64_t e) const {
  return sums_[static_cast<size_t>(bin * num_experts() + e)];
}

double ExpertLoading::share(int64_t bin, int64_t e) const {
  const double n = points(bin);
  return n > 0 ? gate_sum(bin, e) / n : std::numeric_limits<double>::quiet_NaN();
}

double ExpertLoading::load(int64_t bin, int64_t e) const {
  double total = 0;
  for (int64_t b = 0; b < num_bins(); ++b) total += gate_sum(b, e);
  return total > 0 ? gate_sum(bin, e) / total : std::numeric_limits<double>::quiet_NaN();
}

std::string ExpertLoading::csv() const {
  std::ostringstream s;
  s << quantity_ << ",label,points";
  for (const auto& e : experts_) s << ",share_" << e;
  for (const auto& e : experts_) s << ",load_" << e;
  s << "\n";
  for (int64_t b = 0; b < num_bins(); ++b) {
    s << b << "," << labels_[static_cast<size_t>(b)] << "," << number(points(b));
    for (int64_t e = 0; e < num_experts(); ++e) s << "," << number(share(b, e));
    for (int64_t e = 0; e < num_experts(); ++e) s << "," << number(load(b, e));
    s << "\n";
  }
  return s.str();
}

void ExpertLoading::write_csv(const std::string& path) const { io::write_text_atomically(path, csv()); }

void ExpertLoading::write_chart(const std::string& path, const std::string& title) const {
  const int nb = static_cast<int>(num_bins()), ne = static_cast<int>(num_experts());
  const int bar = std::max(4, std::min(14, 600 / std::max(1, nb * ne)));
  const int group = bar * ne + std::max(4, bar);
  const int left = 60, right = 150, top = 40, panel = 220, gap = 60, bottom = 50;
  const int width = left + nb * group + right;
  const int height = top + panel + gap + panel + bottom;
  cv::Mat img(height, std::max(width, 480), CV_8UC3, cv::Scalar(255, 255, 255));
  text(img, title, {left, 24}, 0.55);

  // Panel 1: load(b, e) as grouped bars; the y axis goes to the largest value.
  double ymax = 0;
  for (int b = 0; b < nb; ++b)
    for (int e = 0; e < ne; ++e) {
      const double v = load(b, e);
      if (!std::isnan(v)) ymax = std::max(ymax, v);
    }
  ymax = ymax > 0 ? ymax * 1.1 : 1.0;
  const int y0 = top + panel;
  cv::line(img, {left, top}, {left, y0}, {0, 0, 0});
  cv::line(img, {left, y0}, {left + nb * group, y0}, {0, 0, 0});
  for (int t = 0; t <= 4; ++t) {
    const double v = ymax * t / 4.0;
    const int y = y0 - static_cast<int>(panel * t / 4.0);
    cv::line(img, {left - 3, y}, {left, y}, {0, 0, 0});
    char buf[16];
    std::snprintf(buf, sizeof buf, "%.2f", v);
    text(img, buf, {left - 40, y + 4}, 0.35);
  }
  text(img, "load: share of each expert's gate mass", {left + 4, top + 12}, 0.38, {90, 90, 90});
  for (int b = 0; b < nb; ++b) {
    for (int e = 0; e < ne; ++e) {
      const double v = load(b, e);
      if (std::isnan(v)) continue;
      const int h = static_cast<int>(std::round(panel * v / ymax));
      const int x = left + b * group + e * bar + 2;
      cv::rectangle(img, cv::Rect(x, y0 - h, bar - 1, h), expert_colour(experts_[static_cast<size_t>(e)], static_cast<size_t>(e)),
                    cv::FILLED);
    }
  }
  // Bin labels: every k-th so they do not overlap.
  int widest = 1;
  for (const auto& l : labels_) widest = std::max(widest, text_width(l, 0.35));
  const int every = std::max(1, (widest + 6) / group + 1);
  for (int b = 0; b < nb; b += every) {
    const std::string& l = labels_[static_cast<size_t>(b)];
    text(img, l, {left + b * group + group / 2 - text_width(l, 0.35) / 2, y0 + 14}, 0.35);
  }

  // Panel 2: share(b, e) stacked to 1 per bin.
  const int y1 = y0 + gap + panel;
  cv::line(img, {left, y0 + gap}, {left, y1}, {0, 0, 0});
  cv::line(img, {left, y1}, {left + nb * group, y1}, {0, 0, 0});
  for (int t = 0; t <= 4; ++t) {
    const int y = y1 - static_cast<int>(panel * t / 4.0);
    cv::line(img, {left - 3, y}, {left, y}, {0, 0, 0});
    char buf[16];
    std::snprintf(buf, sizeof buf, "%.2f", t / 4.0);
    text(img, buf, {left - 40, y + 4}, 0.35);
  }
  text(img, "share: mean gate of each expert in the bin", {left + 4, y0 + gap - 6}, 0.38, {90, 90, 90});
  for (int b = 0; b < nb; ++b) {
    double acc = 0;
    for (int e = 0; e < ne; ++e) {
      const double v = share(b, e);
      if (std::isnan(v)) continue;
      const int ya = y1 - static_cast<int>(std::round(panel * acc));
      acc += v;
      const int yb = y1 - static_cast<int>(std::round(panel * acc));
      cv::rectangle(img, cv::Rect(left + b * group + 2, yb, group - std::max(4, bar) + bar - 2, std::max(0, ya - yb)),
                    expert_colour(experts_[static_cast<size_t>(e)], static_cast<size_t>(e)), cv::FILLED);
    }
  }
  for (int b = 0; b < nb; b += every) {
    const std::string& l = labels_[static_cast<size_t>(b)];
    text(img, l, {left + b * group + group / 2 - text_width(l, 0.35) / 2, y1 + 14}, 0.35);
  }
  text(img, quantity_, {left + nb * group / 2 - text_width(quantity_, 0.45) / 2, y1 + 36}, 0.45);

  // Legend.
  const int lx = left + nb * group + 20;
  for (int e = 0; e < ne; ++e) {
    const int y = top + 20 + 20 * e;
    cv::rectangle(img, cv::Rect(lx, y - 10, 12, 12), expert_colour(experts_[static_cast<size_t>(e)], static_cast<size_t>(e)),
                  cv::FILLED);
    text(img, "#" + std::to_string(e + 1) + " " + experts_[static_cast<size_t>(e)], {lx + 18, y}, 0.4);
  }

  std::vector<uchar> png;
  if (!cv::imencode(".png", img, png)) throw std::runtime_error(path + ": PNG encoding failed");
  io::write_file_atomically(path, [&](std::ostream& os) {
    os.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  });
}

void write_loading(const ExpertLoading& loading, const std::string& dir, const std::string& stem, const std::string& title) {
  namespace fs = std::filesystem;
  fs::create_directories(dir);
  loading.write_csv((fs::path(dir) / (stem + ".csv")).string());
  loading.write_chart((fs::path(dir) / (stem + ".png")).string(), title);
}

}  // namespace limoe::stages::analysis

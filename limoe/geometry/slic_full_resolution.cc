// slic_full_resolution(): skimage-0.19-style SLIC in double precision, single-threaded so that
// the labels never depend on the thread count; resize_segments_nearest().
#include "limoe/geometry/slic_full_resolution.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace limoe::geometry {
namespace {

// sRGB in [0, 1] -> CIE-Lab, D65 white, 2 degree observer (skimage's constants).
void srgb_to_lab(const double rgb[3], double lab[3]) {
  double lin[3];
  for (int c = 0; c < 3; ++c) lin[c] = rgb[c] > 0.04045 ? std::pow((rgb[c] + 0.055) / 1.055, 2.4) : rgb[c] / 12.92;
  const double xyz[3] = {(0.412453 * lin[0] + 0.357580 * lin[1] + 0.180423 * lin[2]) / 0.95047,
                         (0.212671 * lin[0] + 0.715160 * lin[1] + 0.072169 * lin[2]) / 1.0,
                         (0.019334 * lin[0] + 0.119193 * lin[1] + 0.950227 * lin[2]) / 1.08883};
  double f[3];
  for (int c = 0; c < 3; ++c) f[c] = xyz[c] > 0.008856 ? std::cbrt(xyz[c]) : 7.787 * xyz[c] + 16.0 / 116.0;
  lab[0] = 116.0 * f[1] - 16.0;
  lab[1] = 500.0 * (f[0] - f[1]);
  lab[2] = 200.0 * (f[1] - f[2]);
}

// Index of i in [0, n) with half-sample reflection at both ends (d c b a | a b c d | d c b a).
int64_t reflect_index(int64_t i, int64_t n) {
  const int64_t period = 2 * n;
  i %= period;
  if (i < 0) i += period;
  return i < n ? i : period - 1 - i;
}

// Separable Gaussian (radius int(4 sigma + 0.5), weights normalised) over rows then columns of
// an interleaved [h, w, 3] image, in place.
void gaussian_blur_lab(std::vector<double>& img, int64_t h, int64_t w, double sigma) {
  if (!(sigma > 0)) return;
  const int64_t radius = static_cast<int64_t>(4.0 * sigma + 0.5);
  std::vector<double> k(static_cast<size_t>(2 * radius + 1));
  double sum = 0;
  for (int64_t t = -radius; t <= radius; ++t) sum += k[static_cast<size_t>(t + radius)] = std::exp(-0.5 * t * t / (sigma * sigma));
  for (double& v : k) v /= sum;
  std::vector<double> tmp(img.size());
  for (int64_t y = 0; y < h; ++y)  // along rows (the y axis)
    for (int64_t x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        double acc = 0;
        for (int64_t t = -radius; t <= radius; ++t)
          acc += k[static_cast<size_t>(t + radius)] * img[static_cast<size_t>((reflect_index(y + t, h) * w + x) * 3 + c)];
        tmp[static_cast<size_t>((y * w + x) * 3 + c)] = acc;
      }
  for (int64_t y = 0; y < h; ++y)  // along columns (the x axis)
    for (int64_t x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        double acc = 0;
        for (int64_t t = -radius; t <= radius; ++t)
          acc += k[static_cast<size_t>(t + radius)] * tmp[static_cast<size_t>((y * w + reflect_index(x + t, w)) * 3 + c)];
        img[static_cast<size_t>((y * w + x) * 3 + c)] = acc;
      }
}

// skimage's regular_grid for a 2-D shape: starts and integer steps of the seed lattice.
struct SeedGrid {
  int64_t start_y, step_y, start_x, step_x;
};

SeedGrid seed_grid(int64_t h, int64_t w, int n) {
  const double space = static_cast<double>(h) * static_cast<double>(w);
  if (space <= n) return {0, 1, 0, 1};
  // The shape as skimage sees it, (1, h, w) sorted ascending: a depth of 1 is always below the
  // cube-root step, so depth takes step 1 and the two image axes share sqrt(h * w / n).
  double steps[2] = {std::sqrt(space / n), std::sqrt(space / n)};
  const int64_t small = std::min(h, w), large = std::max(h, w);
  if (small < steps[0]) {
    steps[0] = static_cast<double>(small);
    steps[1] = static_cast<double>(large) / n;
  }
  const double sy = h <= w ? steps[0] : steps[1], sx = h <= w ? steps[1] : steps[0];
  // Steps rounded half to even (np.round), starts floor(step / 2).
  return {static_cast<int64_t>(std::floor(sy / 2)), std::max<int64_t>(1, static_cast<int64_t>(std::nearbyint(sy))),
          static_cast<int64_t>(std::floor(sx / 2)), std::max<int64_t>(1, static_cast<int64_t>(std::nearbyint(sx)))};
}

struct Seed {
  double y, x, lab[3];
  bool alive = true;
};

// Flood fill of 4-connected same-label pieces in raster order; small pieces join a neighbour.
std::vector<int64_t> connected_pieces(const std::vector<int64_t>& label, int64_t h, int64_t w, int64_t min_size,
                                      int64_t max_size) {
  std::vector<int64_t> out(label.size(), -1);
  std::vector<int64_t> queue(static_cast<size_t>(std::max<int64_t>(max_size, 1)));
  const int64_t dy[4] = {0, 0, 1, -1}, dx[4] = {1, -1, 0, 0};  // the order the neighbour sets `adjacent`
  int64_t next = 0;
  for (int64_t p0 = 0; p0 < h * w; ++p0) {
    if (label[static_cast<size_t>(p0)] < 0 || out[static_cast<size_t>(p0)] >= 0) continue;
    const int64_t own = label[static_cast<size_t>(p0)];
    int64_t adjacent = next;
    out[static_cast<size_t>(p0)] = next;
    queue[0] = p0;
    int64_t size = 1, head = 0;
    while (head < size && size < max_size) {
      const int64_t p = queue[static_cast<size_t>(head)], y = p / w, x = p % w;
      for (int i = 0; i < 4; ++i) {
        const int64_t yy = y + dy[i], xx = x + dx[i];
        if (yy < 0 || yy >= h || xx < 0 || xx >= w) continue;
        const int64_t q = yy * w + xx;
        if (label[static_cast<size_t>(q)] == own && out[static_cast<size_t>(q)] < 0) {
          out[static_cast<size_t>(q)] = next;
          queue[static_cast<size_t>(size++)] = q;
          if (size >= max_size) break;
        } else if (out[static_cast<size_t>(q)] >= 0 && out[static_cast<size_t>(q)] != next) {
          adjacent = out[static_cast<size_t>(q)];
        }
      }
      ++head;
    }
    if (size < min_size) {
      for (int64_t i = 0; i < size; ++i) out[static_cast<size_t>(queue[static_cast<size_t>(i)])] = adjacent;
    } else {
      ++next;
    }
  }
  return out;
}

}  // namespace

at::Tensor slic_full_resolution(const at::Tensor& image, const FullResolutionSlicOptions& o) {
  if (image.dim() != 3 || image.size(2) != 3 || image.scalar_type() != at::kByte)
    throw std::invalid_argument("slic_full_resolution: image must be [H, W, 3] uint8, got " +
                                std::string(c10::str(image.sizes())) + " " + std::string(c10::toString(image.scalar_type())));
  if (o.num_segments < 1) throw std::invalid_argument("slic_full_resolution: num_segments must be >= 1");
  if (!(o.compactness > 0)) throw std::invalid_argument("slic_full_resolution: compactness must be > 0");
  if (o.iterations < 1) throw std::invalid_argument("slic_full_resolution: iterations must be >= 1");
  const int64_t h = image.size(0), w = image.size(1);
  if (h == 0 || w == 0) return at::zeros({h, w}, at::kLong);
  const at::Tensor img8 = image.contiguous();
  const uint8_t* src = img8.data_ptr<uint8_t>();
  const size_t n = static_cast<size_t>(h * w);
  // [0, 1] by the image's own range (skimage rescales to min 0, max 1 before the colour change).
  const double lo = *std::min_element(src, src + 3 * n), hi = *std::max_element(src, src + 3 * n);
  const double span = hi > lo ? hi - lo : 1.0;
  std::vector<double> lab(3 * n);
  for (size_t p = 0; p < n; ++p) {
    const double rgb[3] = {(src[3 * p] - lo) / span, (src[3 * p + 1] - lo) / span, (src[3 * p + 2] - lo) / span};
    srgb_to_lab(rgb, &lab[3 * p]);
  }
  gaussian_blur_lab(lab, h, w, o.sigma);
  for (double& v : lab) v /= o.compactness;

  const SeedGrid g = seed_grid(h, w, o.num_segments);
  std::vector<Seed> seeds;
  for (int64_t y = g.start_y; y < h; y += g.step_y)
    for (int64_t x = g.start_x; x < w; x += g.step_x) seeds.push_back({static_cast<double>(y), static_cast<double>(x), {0, 0, 0}, true});
  // The distance uses the seed lattice's step; the search window is +-2 steps of the lattice that
  // the actual seed count would give (skimage recomputes the grid from it: 100 for 144 seeds on
  // 1600x900 against 98 for 150).
  const double step = static_cast<double>(std::max(g.step_y, g.step_x));
  const SeedGrid win = seed_grid(h, w, static_cast<int>(seeds.size()));
  const double spatial_weight = 1.0 / (step * step);
  std::vector<int64_t> label(n, -1);
  std::vector<double> best(n);
  for (int it = 0; it < o.iterations; ++it) {
    std::fill(best.begin(), best.end(), std::numeric_limits<double>::max());
    for (size_t k = 0; k < seeds.size(); ++k) {
      const Seed& s = seeds[k];
      if (!s.alive) continue;
      // Window +-2 grid steps, bounds truncated toward zero as a C cast of the float.
      const int64_t y0 = static_cast<int64_t>(std::max(s.y - 2.0 * win.step_y, 0.0));
      const int64_t y1 = static_cast<int64_t>(std::min(s.y + 2.0 * win.step_y + 1.0, static_cast<double>(h)));
      const int64_t x0 = static_cast<int64_t>(std::max(s.x - 2.0 * win.step_x, 0.0));
      const int64_t x1 = static_cast<int64_t>(std::min(s.x + 2.0 * win.step_x + 1.0, static_cast<double>(w)));
      for (int64_t y = y0; y < y1; ++y) {
        const double ddy = (s.y - static_cast<double>(y)) * (s.y - static_cast<double>(y));
        for (int64_t x = x0; x < x1; ++x) {
          const double ddx = (s.x - static_cast<double>(x)) * (s.x - static_cast<double>(x));
          const size_t p = static_cast<size_t>(y * w + x);
          double d = (ddy + ddx) * spatial_weight;
          for (int c = 0; c < 3; ++c) {
            const double t = lab[3 * p + static_cast<size_t>(c)] - s.lab[c];
            d += t * t;
          }
          if (best[p] > d) {
            best[p] = d;
            label[p] = static_cast<int64_t>(k);
          }
        }
      }
    }
    std::vector<double> acc(seeds.size() * 5, 0.0);
    std::vector<int64_t> count(seeds.size(), 0);
    for (size_t p = 0; p < n; ++p) {
      if (label[p] < 0) continue;
      const size_t k = static_cast<size_t>(label[p]);
      ++count[k];
      acc[5 * k] += static_cast<double>(static_cast<int64_t>(p) / w);
      acc[5 * k + 1] += static_cast<double>(static_cast<int64_t>(p) % w);
      for (size_t c = 0; c < 3; ++c) acc[5 * k + 2 + c] += lab[3 * p + c];
    }
    for (size_t k = 0; k < seeds.size(); ++k) {
      if (count[k] == 0) {
        seeds[k].alive = false;  // skimage divides by zero here: the seed turns NaN and never wins again
        continue;
      }
      const double m = static_cast<double>(count[k]);
      seeds[k].y = acc[5 * k] / m;
      seeds[k].x = acc[5 * k + 1] / m;
      for (size_t c = 0; c < 3; ++c) seeds[k].lab[c] = acc[5 * k + 2 + c] / m;
    }
  }
  const double mean_size = static_cast<double>(n) / static_cast<double>(seeds.size());
  const std::vector<int64_t> ids = connected_pieces(label, h, w, static_cast<int64_t>(o.min_size_factor * mean_size),
                                                    static_cast<int64_t>(o.max_size_factor * mean_size));
  return at::tensor(ids, at::kLong).view({h, w});
}

at::Tensor resize_segments_nearest(const at::Tensor& ids, int64_t height, int64_t width) {
  if (ids.dim() != 2 || ids.scalar_type() != at::kLong)
    throw std::invalid_argument("resize_segments_nearest: ids must be [H, W] int64");
  const int64_t h = ids.size(0), w = ids.size(1);
  if (h == 0 || w == 0 || height <= 0 || width <= 0) return at::zeros({std::max<int64_t>(height, 0), std::max<int64_t>(width, 0)}, at::kLong);
  const at::Tensor in = ids.contiguous();
  const int64_t* src = in.data_ptr<int64_t>();
  at::Tensor out = at::empty({height, width}, at::kLong);
  int64_t* dst = out.data_ptr<int64_t>();
  std::vector<int64_t> remap;
  int64_t next = 0;
  const double sy = static_cast<double>(h) / static_cast<double>(height), sx = static_cast<double>(w) / static_cast<double>(width);
  for (int64_t y = 0; y < height; ++y) {
    const int64_t yy = std::min(static_cast<int64_t>(std::floor(static_cast<double>(y) * sy)), h - 1);
    for (int64_t x = 0; x < width; ++x) {
      const int64_t xx = std::min(static_cast<int64_t>(std::floor(static_cast<double>(x) * sx)), w - 1);
      const int64_t v = src[yy * w + xx];
      if (v < 0) throw std::invalid_argument("resize_segments_nearest: negative id");
      if (static_cast<size_t>(v) >= remap.size()) remap.resize(static_cast<size_t>(v) + 1, -1);
      if (remap[static_cast<size_t>(v)] < 0) remap[static_cast<size_t>(v)] = next++;
      dst[y * width + x] = remap[static_cast<size_t>(v)];
    }
  }
  return out;
}

}  // namespace limoe::geometry

// upsampled_normalized_segment_mean(): forward and backward loops over full-resolution pixels,
// parallel over views (each view owns its ids and its slice of the gradient).
#include "stages/common/fused_pool_2d.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/autograd.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace limoe::stages {
namespace {

constexpr float kEps = 1e-12f;

// Source rows/columns and weights of align_corners=True bilinear sampling, one entry per output.
struct Axis {
  std::vector<int64_t> i0, i1;
  std::vector<float> w1;  // weight of i1 (i0 gets 1 - w1)
};

Axis make_axis(int64_t in, int64_t out) {
  Axis a;
  a.i0.resize(static_cast<size_t>(out));
  a.i1.resize(static_cast<size_t>(out));
  a.w1.resize(static_cast<size_t>(out));
  // The same arithmetic as ATen's align_corners scale: (in - 1) / (out - 1), in float.
  const float scale = out > 1 ? static_cast<float>(in - 1) / static_cast<float>(out - 1) : 0.0f;
  for (int64_t o = 0; o < out; ++o) {
    const float src = scale * static_cast<float>(o);
    const int64_t i0 = std::min<int64_t>(static_cast<int64_t>(src), in - 1);
    const int64_t i1 = i0 + (i0 < in - 1 ? 1 : 0);
    a.i0[o] = i0;
    a.i1[o] = i1;
    a.w1[o] = src - static_cast<float>(i0);
  }
  return a;
}

// Whether the views' id ranges are pairwise disjoint (then they may be processed in parallel).
bool views_disjoint(const at::Tensor& ids) {
  const int64_t V = ids.size(0);
  if (V <= 1 || ids.numel() == 0) return true;
  const at::Tensor flat = ids.reshape({V, -1});
  const at::Tensor lo = std::get<0>(flat.min(1)), hi = std::get<0>(flat.max(1));
  std::vector<std::pair<int64_t, int64_t>> r;
  for (int64_t v = 0; v < V; ++v) r.emplace_back(lo[v].item<int64_t>(), hi[v].item<int64_t>());
  std::sort(r.begin(), r.end());
  for (size_t i = 1; i < r.size(); ++i)
    if (r[i].first <= r[i - 1].second) return false;
  return true;
}

template <typename Fn>
void for_views(int64_t V, bool parallel, const Fn& fn) {
  if (parallel) {
    at::parallel_for(0, V, 1, [&](int64_t b, int64_t e) {
      for (int64_t v = b; v < e; ++v) fn(v);
    });
  } else {
    for (int64_t v = 0; v < V; ++v) fn(v);
  }
}

class FusedPool2d : public torch::autograd::Function<FusedPool2d> {
 public:
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& lowres,
                            const at::Tensor& pixel_ids, int64_t total) {
    const int64_t V = lowres.size(0), D = lowres.size(1), h = lowres.size(2), w = lowres.size(3);
    const int64_t H = pixel_ids.size(1), W = pixel_ids.size(2);
    const at::Tensor src = lowres.detach().permute({0, 2, 3, 1}).contiguous();  // [V, h, w, D]
    const at::Tensor ids = pixel_ids.contiguous();
    const at::Tensor counts = at::bincount(ids.reshape({-1}), {}, total).to(at::kFloat);
    at::Tensor sum = at::zeros({total, D}, at::kFloat);
    const Axis ay = make_axis(h, H), ax = make_axis(w, W);
    const bool parallel = views_disjoint(ids);
    const float* s = src.data_ptr<float>();
    const int64_t* id = ids.data_ptr<int64_t>();
    float* out = sum.data_ptr<float>();
    for_views(V, parallel, [&](int64_t v) {
      std::vector<float> u(static_cast<size_t>(D));
      const float* sv = s + v * h * w * D;
      for (int64_t y = 0; y < H; ++y) {
        const float wy1 = ay.w1[y], wy0 = 1.0f - wy1;
        const float* r0 = sv + ay.i0[y] * w * D;
        const float* r1 = sv + ay.i1[y] * w * D;
        for (int64_t x = 0; x < W; ++x) {
          const float wx1 = ax.w1[x], wx0 = 1.0f - wx1;
          const float* a = r0 + ax.i0[x] * D;
          const float* b = r0 + ax.i1[x] * D;
          const float* c = r1 + ax.i0[x] * D;
          const float* d = r1 + ax.i1[x] * D;
          float nn = 0.0f;
          for (int64_t k = 0; k < D; ++k) {
            const float val = wy0 * (wx0 * a[k] + wx1 * b[k]) + wy1 * (wx0 * c[k] + wx1 * d[k]);
            u[k] = val;
            nn += val * val;
          }
          const float inv = 1.0f / std::max(std::sqrt(nn), kEps);
          float* o = out + id[(v * H + y) * W + x] * D;
          for (int64_t k = 0; k < D; ++k) o[k] += u[k] * inv;
        }
      }
    });
    const at::Tensor denom = counts.clamp_min(1.0f).unsqueeze(1);
    ctx->save_for_backward({lowres.detach(), ids, counts});
    ctx->saved_data["parallel"] = parallel;
    return sum / denom;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const at::Tensor& lowres = saved[0];
    const at::Tensor& ids = saved[1];
    const at::Tensor& counts = saved[2];
    const bool parallel = ctx->saved_data["parallel"].toBool();
    const int64_t V = lowres.size(0), D = lowres.size(1), h = lowres.size(2), w = lowres.size(3);
    const int64_t H = ids.size(1), W = ids.size(2);
    // d q_s / d n_p = 1 / count_s for every pixel p of s.
    const at::Tensor g = (grads[0].to(at::kFloat) / counts.clamp_min(1.0f).unsqueeze(1)).contiguous();
    const at::Tensor src = lowres.permute({0, 2, 3, 1}).contiguous();
    at::Tensor gsrc = at::zeros_like(src);  // [V, h, w, D]
    const Axis ay = make_axis(h, H), ax = make_axis(w, W);
    const float* s = src.data_ptr<float>();
    const float* gp = g.data_ptr<float>();
    const int64_t* id = ids.data_ptr<int64_t>();
    float* gs = gsrc.data_ptr<float>();
    for_views(V, parallel, [&](int64_t v) {
      std::vector<float> u(static_cast<size_t>(D)), du(static_cast<size_t>(D));
      const float* sv = s + v * h * w * D;
      float* gv = gs + v * h * w * D;
      for (int64_t y = 0; y < H; ++y) {
        const float wy1 = ay.w1[y], wy0 = 1.0f - wy1;
        const int64_t o0 = ay.i0[y] * w * D, o1 = ay.i1[y] * w * D;
        for (int64_t x = 0; x < W; ++x) {
          const float wx1 = ax.w1[x], wx0 = 1.0f - wx1;
          const int64_t ca = o0 + ax.i0[x] * D, cb = o0 + ax.i1[x] * D, cc = o1 + ax.i0[x] * D, cd = o1 + ax.i1[x] * D;
          float nn = 0.0f;
          for (int64_t k = 0; k < D; ++k) {
            const float val = wy0 * (wx0 * sv[ca + k] + wx1 * sv[cb + k]) + wy1 * (wx0 * sv[cc + k] + wx1 * sv[cd + k]);
            u[k] = val;
            nn += val * val;
          }
          const float norm = std::sqrt(nn);
          const float* gi = gp + id[(v * H + y) * W + x] * D;
          if (norm > kEps) {
            // d(u/|u|) = (g - n (n . g)) / |u|
            const float inv = 1.0f / norm;
            float ng = 0.0f;
            for (int64_t k = 0; k < D; ++k) ng += u[k] * inv * gi[k];
            for (int64_t k = 0; k < D; ++k) du[k] = (gi[k] - u[k] * inv * ng) * inv;
          } else {
            for (int64_t k = 0; k < D; ++k) du[k] = gi[k] / kEps;
          }
          const float wa = wy0 * wx0, wb = wy0 * wx1, wc = wy1 * wx0, wd = wy1 * wx1;
          for (int64_t k = 0; k < D; ++k) {
            gv[ca + k] += wa * du[k];
            gv[cb + k] += wb * du[k];
            gv[cc + k] += wc * du[k];
            gv[cd + k] += wd * du[k];
          }
        }
      }
    });
    return {gsrc.permute({0, 3, 1, 2}).contiguous(), at::Tensor(), at::Tensor()};
  }
};

}  // namespace

at::Tensor upsampled_normalized_segment_mean(const at::Tensor& lowres, const at::Tensor& pixel_ids, int64_t total) {
  TORCH_CHECK(lowres.dim() == 4 && lowres.scalar_type() == at::kFloat,
              "upsampled_normalized_segment_mean: lowres must be [V, D, h, w] float32, got ", lowres.sizes(), " ",
              lowres.scalar_type());
  TORCH_CHECK(pixel_ids.dim() == 3 && pixel_ids.scalar_type() == at::kLong && pixel_ids.size(0) == lowres.size(0),
              "upsampled_normalized_segment_mean: pixel_ids must be [V, H, W] int64 with V = ", lowres.size(0),
              ", got ", pixel_ids.sizes());
  TORCH_CHECK(lowres.size(2) > 0 && lowres.size(3) > 0 && pixel_ids.size(1) > 0 && pixel_ids.size(2) > 0,
              "upsampled_normalized_segment_mean: empty map");
  TORCH_CHECK(total >= 0, "upsampled_normalized_segment_mean: total must be >= 0");
  if (pixel_ids.numel() > 0)
    TORCH_CHECK(pixel_ids.min().item<int64_t>() >= 0 && pixel_ids.max().item<int64_t>() < total,
                "upsampled_normalized_segment_mean: pixel_ids outside [0, ", total, ")");
  return FusedPool2d::apply(lowres, pixel_ids, total);
}

}  // namespace limoe::stages

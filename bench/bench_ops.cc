// limoe_bench_ops: speed of the ops library on real scans. Prints, per voxelization of the
// SemanticKITTI and nuScenes fixture scans: kernel-map build time (ours at 1 and 2 threads vs a
// plain std::unordered_map build of the same map), sparse conv forward and forward+backward
// GFLOP/s against dense torch::mm_out on the same shapes, and the 1 -> 2 thread speed-up.
// Every sparse-conv figure is also given as a ratio to two dense floors measured at the start
// (bench/peak_rate.h): torch::mm_out (OpenBLAS, AVX2-limited here by OPENBLAS_CORETYPE=Haswell)
// and this CPU's real fp32 peak (our packed AVX-512 tile GEMM, 8192x256x256). LIMOE_ISA picks
// the tile kernel of the convs (the peak always uses the widest). Last, limoe::dense_linear on
// FRNet's point-layer shapes (fp32 and bf16) against torch::nn::functional::linear on the
// concatenated inputs (what those layers ran before).
// Not a test: it never fails on time (it does fail if our map differs from the baseline's).
//
// Usage: limoe_bench_ops [--reps N] [--fixtures DIR] [--channels 32,64,128] [--skip-maps] [--skip-convs]
#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "bench/peak_rate.h"
#include "bench/measure.h"
#include "ops/cpu/tile_gemm.h"
#include "ops/dense_linear.h"
#include "ops/hash/coord_hash.h"
#include "ops/kernel_map.h"
#include "limoe/io/process_setup.h"
#include "ops/version.h"
#include "ops/voxelize.h"

namespace {

namespace hash = limoe::ops::hash;
using limoe::ops::KernelMap;

struct Options {
  int reps = 7;
  std::string fixtures = LIMOE_FIXTURES_DIR;
  std::vector<int64_t> channels = {32, 64, 128};
  bool skip_maps = false;
  bool skip_convs = false;
};

// The two dense floors of the run (peak_rate.h), measured once at the start.
struct Floors {
  limoe::bench::DenseRate mm, peak;
};

// Reads a float32 scan of `fields` values per point (KITTI 4, nuScenes 5) and keeps x, y, z.
at::Tensor read_scan(const std::string& path, int fields) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw std::runtime_error("cannot open scan " + path);
  const std::streamsize bytes = in.tellg();
  if (bytes % (fields * 4) != 0)
    throw std::runtime_error(path + ": size " + std::to_string(bytes) + " is not a multiple of " +
                             std::to_string(fields * 4));
  in.seekg(0);
  std::vector<float> raw(bytes / 4);
  in.read(reinterpret_cast<char*>(raw.data()), bytes);
  const int64_t n = bytes / (fields * 4);
  return at::from_blob(raw.data(), {n, fields}, at::kFloat).slice(1, 0, 3).clone();
}

template <typename Fn>
auto with_threads(int n, Fn&& fn) {
  at::set_num_threads(n);
  return fn();
}

// Median and best of `reps` timed runs after one warm-up run.
struct Timing {
  double median_ms, best_ms;
};
Timing time_it(int reps, const std::function<void()>& fn) {
  fn();
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                    .count());
  }
  std::sort(t.begin(), t.end());
  return {t[t.size() / 2], t.front()};
}

// The same function at 1 and at 2 ATen threads, in alternating blocks (1, 2, 1, 2) of `reps`
// timed runs each. Why blocks that alternate: on a shared VM a neighbour's burst lasts seconds,
// and one block per thread count lets a burst land on one side only; but the thread count must
// not change between single runs either: at::set_num_threads rebuilds ATen's pthreadpool, whose
// new threads spin for milliseconds on the second core (a 2-thread run right after a switch ran
// at 1-thread speed). So each block starts with >= 50 ms of untimed warm-up runs.
struct ThreadPair {
  Timing one, two;
  double speedup() const { return one.best_ms / two.best_ms; }
};
ThreadPair time_1_vs_2_threads(int reps, const std::function<void()>& fn) {
  using Clock = std::chrono::steady_clock;
  std::vector<double> t[2];
  for (int block = 0; block < 4; ++block) {
    const int n = 1 + block % 2;
    at::set_num_threads(n);
    const auto w0 = Clock::now();
    for (int w = 0; w < 2 || Clock::now() - w0 < std::chrono::milliseconds(50); ++w) fn();
    for (int r = 0; r < reps; ++r) {
      const auto t0 = Clock::now();
      fn();
      t[n - 1].push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
  }
  ThreadPair p{};
  for (int n = 0; n < 2; ++n) {
    std::sort(t[n].begin(), t[n].end());
    (n == 0 ? p.one : p.two) = {t[n][t[n].size() / 2], t[n].front()};
  }
  at::set_num_threads(2);
  return p;
}

// Speed-ups from 1 to 2 threads collected over the run, for the closing summary line.
std::vector<std::pair<std::string, double>>& speedups() {
  static std::vector<std::pair<std::string, double>> all;
  return all;
}

// Best of `reps` runs in CPU time of the calling thread (bench/measure.h): only meaningful
// single-threaded (ATen at 1 thread, OpenBLAS at 1 thread), but then robust to a loaded machine.
double cpu_best_ms(int reps, const std::function<void()>& fn) {
  return limoe::bench::best_ms(reps, limoe::bench::thread_cpu_ms, fn);
}

// The baseline: the same map with std::unordered_map, single-threaded, same output layout.
struct PlainMap {
  std::vector<int32_t> out_coords, in_index, out_index;
  std::vector<int64_t> counts;
};
PlainMap unordered_map_build(const at::Tensor& coords, int64_t K, int64_t s) {
  const int64_t m = coords.size(0);
  const int32_t* c = coords.data_ptr<int32_t>();
  std::unordered_map<uint64_t, int32_t> table;
  table.reserve(m);
  for (int64_t r = 0; r < m; ++r)
    table.emplace(hash::pack(c[4 * r], c[4 * r + 1], c[4 * r + 2], c[4 * r + 3]),
                  static_cast<int32_t>(r));
  PlainMap pm;
  std::vector<uint64_t> out_keys;
  if (s == 1) {
    for (int64_t r = 0; r < m; ++r)
      out_keys.push_back(hash::pack(c[4 * r], c[4 * r + 1], c[4 * r + 2], c[4 * r + 3]));
  } else {
    auto fdiv = [s](int64_t a) { return a >= 0 ? a / s : -((-a + s - 1) / s); };
    std::unordered_set<uint64_t> seen;
    seen.reserve(m);
    for (int64_t r = 0; r < m; ++r)
      seen.insert(hash::pack(c[4 * r], fdiv(c[4 * r + 1]), fdiv(c[4 * r + 2]), fdiv(c[4 * r + 3])));
    out_keys.assign(seen.begin(), seen.end());
    std::sort(out_keys.begin(), out_keys.end());
  }
  for (uint64_t k : out_keys)
    for (int f = 0; f < 4; ++f) pm.out_coords.push_back(static_cast<int32_t>(hash::unpack(k, f)));
  const int64_t k3 = K * K * K;
  std::vector<std::vector<int32_t>> ins(k3), outs(k3);
  for (size_t o = 0; o < out_keys.size(); ++o) {
    const uint64_t key = out_keys[o];
    const int64_t b = hash::unpack(key, 0);
    const int64_t x = s * hash::unpack(key, 1), y = s * hash::unpack(key, 2),
                  z = s * hash::unpack(key, 3);
    for (int64_t k = 0; k < k3; ++k) {
      const auto d = limoe::ops::kernel_offset(k, K, 1);
      auto it = table.find(hash::pack(b, x + d[0], y + d[1], z + d[2]));
      if (it == table.end()) continue;
      ins[k].push_back(it->second);
      outs[k].push_back(static_cast<int32_t>(o));
    }
  }
  for (int64_t k = 0; k < k3; ++k) {
    pm.counts.push_back(static_cast<int64_t>(ins[k].size()));
    pm.in_index.insert(pm.in_index.end(), ins[k].begin(), ins[k].end());
    pm.out_index.insert(pm.out_index.end(), outs[k].begin(), outs[k].end());
  }
  return pm;
}

bool same_map(const KernelMap& a, const PlainMap& b) {
  auto eq = [](const at::Tensor& t, const auto& v) {
    return t.numel() == static_cast<int64_t>(v.size()) &&
           std::memcmp(t.data_ptr(), v.data(), v.size() * sizeof(v[0])) == 0;
  };
  return eq(a.out_coords, b.out_coords) && eq(a.in_index, b.in_index) &&
         eq(a.out_index, b.out_index) && eq(a.offset_counts, b.counts);
}

void bench_maps(const std::string& name, const at::Tensor& coords, const Options& opt) {
  for (auto [K, s] : {std::pair<int64_t, int64_t>{3, 1}, {2, 2}}) {
    KernelMap ours;
    auto build = [&] { ours = limoe::ops::build_kernel_map(coords, K, s, 1, false, c10::nullopt); };
    const ThreadPair tp = time_1_vs_2_threads(opt.reps, build);
    const Timing &t1 = tp.one, &t2 = tp.two;
    speedups().emplace_back("map " + name + " K=" + std::to_string(K) + " s=" + std::to_string(s),
                            tp.speedup());
    PlainMap plain;
    const Timing tb = time_it(std::max(2, opt.reps / 2), [&] { plain = unordered_map_build(coords, K, s); });
    const bool same = same_map(ours, plain);
    const double c1 = with_threads(1, [&] { return cpu_best_ms(opt.reps, build); });
    const double cb = cpu_best_ms(std::max(2, opt.reps / 2), [&] { plain = unordered_map_build(coords, K, s); });
    std::printf(
        "map  %-24s K=%ld s=%ld  voxels %7ld  pairs %8ld | ours 1T %7.2f ms  2T %7.2f ms | "
        "unordered_map %7.2f ms | speed-up vs baseline 1T %5.1fx  2T %5.1fx | 1->2T %4.2fx (best "
        "%.2f / %.2f ms) | "
        "cpu-time 1T ours %6.2f ms, baseline %7.2f ms, %5.1fx | same map: %s\n",
        name.c_str(), K, s, coords.size(0), ours.in_index.numel(), t1.median_ms, t2.median_ms,
        tb.median_ms, tb.median_ms / t1.median_ms, tb.median_ms / t2.median_ms,
        tp.speedup(), t1.best_ms, t2.best_ms, c1, cb, cb / c1, same ? "yes" : "NO");
    if (!same) throw std::runtime_error("our kernel map differs from the unordered_map baseline");
  }
}

void bench_conv(const std::string& name, const at::Tensor& coords, const Options& opt,
                const Floors& fl) {
  const KernelMap map = limoe::ops::build_kernel_map(coords, 3, 1, 1, false, c10::nullopt);
  const int64_t pairs = map.in_index.numel();
  for (int64_t c : opt.channels) {
    const double flops = 2.0 * pairs * c * c;
    at::Tensor feats = at::randn({coords.size(0), c});
    at::Tensor weight = at::randn({27, c, c}) * (1.0 / std::sqrt(27.0 * c));
    at::Tensor grad = at::randn({map.num_out(), c});
    auto fwd = [&] { (void)limoe::ops::sparse_conv3d_mapped(feats, weight, map); };
    at::Tensor f = feats.clone().requires_grad_(true);
    at::Tensor w = weight.clone().requires_grad_(true);
    auto fwd_bwd = [&] {
      f.mutable_grad() = at::Tensor();
      w.mutable_grad() = at::Tensor();
      limoe::ops::sparse_conv3d_mapped(f, w, map).backward(grad);
    };
    const ThreadPair fp = time_1_vs_2_threads(opt.reps, fwd);
    const ThreadPair fbp = time_1_vs_2_threads(opt.reps, fwd_bwd);
    const Timing &f1 = fp.one, &f2 = fp.two, &fb1 = fbp.one, &fb2 = fbp.two;
    const std::string tag = "conv " + name + " C=" + std::to_string(c);
    speedups().emplace_back(tag + " fwd", fp.speedup());
    speedups().emplace_back(tag + " fwd+bwd", fbp.speedup());
    // Dense baseline on the same shapes: one GEMM over all pairs, preallocated outputs
    // (OpenBLAS with its own threads, as torch::mm runs in the networks).
    at::Tensor a = at::randn({pairs, c}), b = at::randn({c, c}), y = at::empty({pairs, c});
    at::Tensor gy = at::randn({pairs, c}), ga = at::empty({pairs, c}), gb = at::empty({c, c});
    const Timing mm = time_it(opt.reps, [&] { at::mm_out(y, a, b); });
    const Timing mm3 = time_it(opt.reps, [&] {
      at::mm_out(y, a, b);
      at::mm_out(ga, gy, b.t());
      at::mm_out(gb, a.t(), gy);
    });
    auto gf = [](double fl, const Timing& t) { return fl / (t.median_ms * 1e6); };
    // Fully single-threaded, in CPU time: ours at 1 ATen thread vs OpenBLAS at 1 thread.
    limoe::bench::set_blas_threads(1);
    const double cf = with_threads(1, [&] { return cpu_best_ms(opt.reps, fwd); });
    const double cfb = with_threads(1, [&] { return cpu_best_ms(opt.reps, fwd_bwd); });
    const double cmm = cpu_best_ms(opt.reps, [&] { at::mm_out(y, a, b); });
    const double cmm3 = cpu_best_ms(opt.reps, [&] {
      at::mm_out(y, a, b);
      at::mm_out(ga, gy, b.t());
      at::mm_out(gb, a.t(), gy);
    });
    limoe::bench::set_blas_threads(2);
    at::set_num_threads(2);
    const double f1t = flops / (cf * 1e6), fb1t = 3 * flops / (cfb * 1e6);
    const double f2t = gf(flops, f2), fb2t = gf(3 * flops, fb2);
    std::printf(
        "conv %-24s K=3 C=%3ld vs floors, %s: 1T cpu-time fwd %6.1f = %4.2f x mm_out %5.1f, "
        "%4.2f x peak %5.1f | fwd+bwd %6.1f = %4.2f x mm_out, %4.2f x peak | 2T wall fwd %6.1f "
        "= %4.2f x mm_out %5.1f, %4.2f x peak %5.1f | fwd+bwd %6.1f = %4.2f x mm_out, %4.2f x "
        "peak\n",
        name.c_str(), c, limoe::ops::cpu::tile_fma_isa(), f1t, f1t / fl.mm.gflops_1t,
        fl.mm.gflops_1t, f1t / fl.peak.gflops_1t, fl.peak.gflops_1t, fb1t,
        fb1t / fl.mm.gflops_1t, fb1t / fl.peak.gflops_1t, f2t, f2t / fl.mm.gflops_2t,
        fl.mm.gflops_2t, f2t / fl.peak.gflops_2t, fl.peak.gflops_2t, fb2t,
        fb2t / fl.mm.gflops_2t, fb2t / fl.peak.gflops_2t);
    std::printf(
        "conv %-24s K=3 C=%3ld cpu-time 1T: fwd %6.1f GFLOP/s vs dense %6.1f (ratio %4.2f) | "
        "fwd+bwd %6.1f vs dense %6.1f (ratio %4.2f)\n",
        name.c_str(), c, flops / (cf * 1e6), flops / (cmm * 1e6), cmm / cf,
        3 * flops / (cfb * 1e6), 3 * flops / (cmm3 * 1e6), cmm3 / cfb);
    // bf16 inference forward (only with the AVX512_BF16 kernel: the scalar fallback is slow).
    if (std::string(limoe::ops::cpu::tile_dot_bf16_isa()) == "avx512bf16") {
      const at::Tensor fh = feats.to(at::kBFloat16), wh = weight.to(at::kBFloat16);
      auto fwd16 = [&] {
        at::NoGradGuard no_grad;
        (void)limoe::ops::sparse_conv3d_mapped(fh, wh, map);
      };
      const ThreadPair hp = time_1_vs_2_threads(opt.reps, fwd16);
      const double ch = with_threads(1, [&] { return cpu_best_ms(opt.reps, fwd16); });
      at::set_num_threads(2);
      const double h1 = flops / (ch * 1e6), h2 = gf(flops, hp.two);
      std::printf(
          "conv %-24s K=3 C=%3ld bf16 fwd (avx512bf16): 1T cpu-time %6.1f GFLOP/s = %4.2f x "
          "mm_out, %4.2f x fp32 peak, %4.2f x our fp32 fwd | 2T wall %7.2f ms %6.1f = %4.2f x "
          "mm_out, %4.2f x fp32 peak, %4.2f x our fp32 fwd | 1->2T %4.2fx\n",
          name.c_str(), c, h1, h1 / fl.mm.gflops_1t, h1 / fl.peak.gflops_1t, h1 / f1t,
          hp.two.median_ms, h2, h2 / fl.mm.gflops_2t, h2 / fl.peak.gflops_2t, h2 / f2t,
          hp.speedup());
    }
    std::printf(
        "conv %-24s K=3 C=%3ld pairs %8ld | fwd %7.2f ms %6.1f GFLOP/s (1T %6.1f) | dense mm "
        "%6.1f GFLOP/s | ratio %4.2f | fwd+bwd %7.2f ms %6.1f GFLOP/s (1T %6.1f) | dense %6.1f "
        "| ratio %4.2f | 1->2T fwd %4.2fx fwd+bwd %4.2fx\n",
        name.c_str(), c, pairs, f2.median_ms, gf(flops, f2), gf(flops, f1), gf(flops, mm),
        gf(flops, f2) / gf(flops, mm), fb2.median_ms, gf(3 * flops, fb2), gf(3 * flops, fb1),
        gf(3 * flops, mm3), gf(3 * flops, fb2) / gf(3 * flops, mm3), fp.speedup(),
        fbp.speedup());
  }
}

// limoe::dense_linear on the point layers of the paper-size FRNet at the SemanticKITTI fixture's
// 124,668 points: each row gives the input blocks (as FRNet hands them over: the gathered pixel
// features are a strided [N, C] view), 1-thread CPU-time GFLOP/s of torch's linear on their
// concatenation (cat included, as the layers ran before), of ours in fp32 and in bf16, and the
// ratios to the floors.
void bench_dense_linear(const Floors& fl, const Options& opt) {
  struct Shape {
    const char* what;
    std::vector<int64_t> blocks;  // input widths; the first is strided when `strided`
    int64_t out;
    bool strided;
  };
  const std::vector<Shape> shapes = {
      {"encoder 128->256", {128}, 256, false},
      {"point_stem [128 px | 256]->128", {128, 256}, 128, true},
      {"point_fusion [128 px | 128]->128", {128, 128}, 128, true},
      {"point_fuse 5x128->256", {128, 128, 128, 128, 128}, 256, false},
      {"decode 128->128", {128}, 128, true},
  };
  const int64_t n = 124668;
  for (const Shape& sh : shapes) {
    std::vector<at::Tensor> parts;
    int64_t k = 0;
    for (size_t i = 0; i < sh.blocks.size(); ++i) {
      parts.push_back(i == 0 && sh.strided ? at::randn({sh.blocks[i], n}).t() : at::randn({n, sh.blocks[i]}));
      k += sh.blocks[i];
    }
    const at::Tensor w = at::randn({sh.out, k}) / std::sqrt(double(k)), wb = w.to(at::kBFloat16);
    const double flops = 2.0 * n * k * sh.out;
    auto gf = [&](double ms) { return flops / (ms * 1e6); };
    const int before = limoe::bench::blas_threads();
    limoe::bench::set_blas_threads(1);
    const double torch_ms = with_threads(1, [&] {
      return cpu_best_ms(opt.reps, [&] { at::linear(parts.size() == 1 ? parts[0] : at::cat(parts, 1), w); });
    });
    if (before > 0) limoe::bench::set_blas_threads(before);
    const double ours_ms =
        with_threads(1, [&] { return cpu_best_ms(opt.reps, [&] { limoe::ops::dense_linear(parts, w, c10::nullopt); }); });
    const double bf16_ms = limoe::ops::cpu::cpu_has_bf16()
                               ? with_threads(1, [&] {
                                   return cpu_best_ms(opt.reps, [&] { limoe::ops::dense_linear(parts, wb, c10::nullopt); });
                                 })
                               : 0.0;
    std::printf("dense_linear %-34s N=%ld K=%3ld O=%3ld | 1T GFLOP/s: torch cat+linear %6.1f | ours fp32 %6.1f "
                "(%4.2f x torch, %4.2f x mm_out, %4.2f x fp32 peak) | ours bf16 %6.1f (%4.2f x ours fp32)\n",
                sh.what, n, k, sh.out, gf(torch_ms), gf(ours_ms), torch_ms / ours_ms, gf(ours_ms) / fl.mm.gflops_1t,
                gf(ours_ms) / fl.peak.gflops_1t, bf16_ms > 0 ? gf(bf16_ms) : 0.0, bf16_ms > 0 ? ours_ms / bf16_ms : 0.0);
  }
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::runtime_error("limoe_bench_ops: " + a + " needs a value");
      return argv[++i];
    };
    if (a == "--reps") {
      o.reps = std::stoi(value());
    } else if (a == "--fixtures") {
      o.fixtures = value();
    } else if (a == "--channels") {
      o.channels.clear();
      const std::string v = value();
      size_t p = 0;
      while (p < v.size()) {
        const size_t q = v.find(',', p);
        o.channels.push_back(std::stoll(v.substr(p, q - p)));
        p = q == std::string::npos ? v.size() : q + 1;
      }
    } else if (a == "--skip-maps") {
      o.skip_maps = true;
    } else if (a == "--skip-convs") {
      o.skip_convs = true;
    } else if (a == "--help" || a == "-h") {
      std::printf("usage: limoe_bench_ops [--reps N] [--fixtures DIR] [--channels 32,64,128] "
                  "[--skip-maps] [--skip-convs]\n");
      std::exit(0);
    } else {
      throw std::runtime_error("limoe_bench_ops: unknown argument " + a);
    }
  }
  if (o.reps < 1) throw std::runtime_error("limoe_bench_ops: --reps must be >= 1");
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  limoe::io::prepare_process(argv);
  try {
    const Options opt = parse(argc, argv);
    at::manual_seed(0);
    std::string load = "?";
    if (std::ifstream la("/proc/loadavg"); la) std::getline(la, load);
    std::printf("limoe_bench_ops: liblimoe_ops %s, tile kernel %s, OpenBLAS threads %d, reps %d "
                "(median of reps after a warm-up; 1->2T from the best of alternating blocks), load average %s\n",
                limoe::ops::library_version().c_str(), limoe::ops::cpu::tile_fma_isa(),
                limoe::bench::blas_threads(), opt.reps, load.c_str());
    const at::Tensor kitti =
        read_scan(opt.fixtures + "/squeezesegv3/sample_data/sequences/00/velodyne/000000.bin", 4);
    const at::Tensor nusc = read_scan(
        opt.fixtures +
            "/mmdet3d/demo/data/nuscenes/"
            "n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin",
        5);
    auto cubic = [](const at::Tensor& xyz, double size) {
      return std::get<0>(limoe::ops::voxelize(xyz, at::zeros({xyz.size(0)}, at::kLong),
                                              {size, size, size}));
    };
    auto cylindrical = [](const at::Tensor& xyz) {
      at::Tensor x = xyz.select(1, 0), y = xyz.select(1, 1);
      at::Tensor polar = at::stack({at::sqrt(x * x + y * y), at::atan2(y, x) * (180.0 / M_PI),
                                    xyz.select(1, 2)}, 1);
      return std::get<0>(limoe::ops::voxelize(polar, at::zeros({xyz.size(0)}, at::kLong),
                                              {0.1, 1.0, 0.1}));
    };
    std::vector<std::pair<std::string, at::Tensor>> sets = {
        {"kitti cubic 0.05", cubic(kitti, 0.05)},
        {"kitti cyl 0.1/1deg/0.1", cylindrical(kitti)},
        {"nuscenes cubic 0.05", cubic(nusc, 0.05)},
    };
    Floors fl;
    fl.mm = limoe::bench::mm_out_rate();
    fl.peak = limoe::bench::tile_gemm_rate();
    at::set_num_threads(2);
    std::printf("floors: %s %.1f GFLOP/s 2T wall, %.1f 1T cpu-time | real fp32 peak %s %.1f "
                "GFLOP/s 2T wall, %.1f 1T cpu-time | convs run tile kernel %s\n",
                fl.mm.what.c_str(), fl.mm.gflops_2t, fl.mm.gflops_1t, fl.peak.what.c_str(),
                fl.peak.gflops_2t, fl.peak.gflops_1t, limoe::ops::cpu::tile_fma_isa());
    if (!opt.skip_maps)
      for (const auto& [name, coords] : sets) bench_maps(name, coords, opt);
    if (!opt.skip_convs)
      for (const auto& [name, coords] : sets) bench_conv(name, coords, opt, fl);
    bench_dense_linear(fl, opt);
    at::set_num_threads(2);
    // Closing summary: the 1 -> 2 thread speed-ups (best of alternating blocks), weakest first.
    auto all = speedups();
    std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
    if (!all.empty()) {
      double log_sum = 0;
      for (const auto& [what, x] : all) log_sum += std::log(x);
      std::printf("1->2 threads: geometric mean %.2fx over %zu measurements; weakest %s %.2fx; "
                  "strongest %s %.2fx\n",
                  std::exp(log_sum / all.size()), all.size(), all.front().first.c_str(),
                  all.front().second, all.back().first.c_str(), all.back().second);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "limoe_bench_ops: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

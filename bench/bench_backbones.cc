// bench_backbones: forward latency per scan of the paper-size experts on the real fixture scans,
// with peak memory and the FLOP floor (multiply-adds / dense torch::mm rate of the same run).
// Not for: correctness (tests/backbones/) or training speed.
#include <torch/torch.h>
#include <torch/csrc/autograd/profiler_legacy.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <time.h>

#include "backbones/precision.h"
#include "bench/bench_args.h"
#include "bench/measure.h"
#include "backbones/registry.h"
#include "backbones/single_scan.h"
#include "limoe/config/config.h"
#include "limoe/io/process_setup.h"
#include "limoe/io/runtime.h"

namespace bb = limoe::backbones;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// CPU time of all threads of the process. Why beside wall time: on the shared VM a run can be
// descheduled for seconds between the mm-rate sample and the forward; CPU time is charged only
// while running, so forward CPU / mm CPU is the steadier ratio (it counts spinning as work).
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// [N, stride] float32 records -> the first 4 columns.
at::Tensor read_points(const fs::path& path, int64_t stride) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path.string() + ": cannot open");
  std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const int64_t row = stride * 4;
  if (bytes.empty() || bytes.size() % row != 0)
    throw std::runtime_error(path.string() + ": size is not a multiple of " + std::to_string(row));
  const int64_t n = static_cast<int64_t>(bytes.size()) / row;
  return torch::from_blob(bytes.data(), {n, stride}, torch::kFloat).slice(1, 0, 4).clone();
}


struct Rate {
  double wall = 0;  // GFLOP per wall second
  double cpu = 0;   // GFLOP per CPU second (all threads)
};

// Dense float32 GEMM rate (GFLOP/s) with a preallocated output (docs/toolchain.md pitfall 9).
Rate mm_gflops() {
  at::Tensor a = torch::randn({8192, 256}), b = torch::randn({256, 256}), c = torch::empty({8192, 256});
  for (int i = 0; i < 3; ++i) torch::mm_out(c, a, b);
  double best = 1e30, best_cpu = 1e30;
  for (int r = 0; r < 5; ++r) {
    auto t0 = Clock::now();
    const double c0 = process_cpu_seconds();
    for (int i = 0; i < 10; ++i) torch::mm_out(c, a, b);
    best = std::min(best, seconds_since(t0) / 10);
    best_cpu = std::min(best_cpu, (process_cpu_seconds() - c0) / 10);
  }
  const double gflop = 2.0 * 8192 * 256 * 256 / 1e9;
  return {gflop / best, gflop / best_cpu};
}

struct Scan {
  std::string name;
  at::Tensor points;
  std::string frnet_config;  // the range view of that dataset
};

}  // namespace

int main(int argc, char** argv) {
  limoe::io::prepare_process(argv);
  int threads = 2, reps = 3;
  std::string only, precision = "fp32", profile_dir;
  fs::path fixtures = LIMOE_FIXTURES_DIR;
  const auto stop = limoe::bench::parse_bench_args(
      argc, argv,
      {{"--threads", [&](const std::string& v) { threads = std::stoi(v); }},
       {"--reps", [&](const std::string& v) { reps = std::stoi(v); }},
       {"--net", [&](const std::string& v) { only = v; }},
       {"--fixtures", [&](const std::string& v) { fixtures = v; }},
       {"--precision", [&](const std::string& v) { precision = v; }},
       {"--profile", [&](const std::string& v) { profile_dir = v; }}},
      "usage: bench_backbones [--threads 2] [--reps 3] [--net NAME] [--fixtures DIR] [--precision fp32|bf16|both]\n"
      "                       [--profile DIR]  (one more forward per row under LibTorch's profiler: DIR/<row>.trace.json,\n"
      "                                         summed per op by scripts/profile_ops.py)");
  if (stop) return *stop;
  const std::vector<bb::Precision> precisions = limoe::bench::precisions_from_flag(precision, "bench_backbones");
  limoe::io::configure_threads(threads);
  torch::manual_seed(0);
  std::vector<Scan> scans;
  scans.push_back({"SemanticKITTI 00/000000",
                   read_points(fixtures / "squeezesegv3/sample_data/sequences/00/velodyne/000000.bin", 4),
                   "configs/_base_/models/frnet_semantickitti.json"});
  for (const auto& e : fs::directory_iterator(fixtures / "mmdet3d/demo/data/nuscenes")) {
    const std::string n = e.path().filename().string();
    if (n.find("LIDAR_TOP") != std::string::npos && n.size() > 8 && n.substr(n.size() - 8) == ".pcd.bin") {
      scans.push_back({"nuScenes LIDAR_TOP", read_points(e.path(), 5), "configs/_base_/models/frnet.json"});
      break;
    }
  }
  const Rate gflops = mm_gflops();
  std::printf("threads %d, reps %d, dense torch::mm (8192x256 @ 256x256, mm_out): %.1f GFLOP/s wall, "
              "%.1f GFLOP per CPU second\n",
              threads, reps, gflops.wall, gflops.cpu);
  std::printf("| scan | points | net | precision | params | voxels | GMAC | floor ms | median ms | ratio | CPU floor ms | CPU ms | CPU ratio | kernel maps ms | peak RSS MiB (+ over start) | mm GFLOP/s | fp32 / this |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& scan : scans) {
    for (const auto& name : bb::registered_backbones()) {
      if (!only.empty() && name != only) continue;
      const std::string cfg_file = name == "frnet" ? scan.frnet_config : bb::base_config_file(name);
      auto cfg = limoe::config::load_config((fs::path(LIMOE_SOURCE_DIR) / cfg_file).string());
      auto net = bb::build_backbone(cfg);
      net->eval();
      torch::NoGradGuard no_grad;
      double fp32_median = 0;
      for (const bb::Precision prec : precisions) {
        bb::apply_precision(*net, prec, "bench_backbones");
        bb::BackboneInput in = bb::single_scan_input(scan.points);
        net->forward(in);  // warm-up (allocator, oneDNN primitives)
        // The mm rate is measured again beside each net: on a shared machine the rate of the moment
        // is the honest floor.
        const Rate rate = mm_gflops();
        const double rss_before = limoe::bench::status_mib("VmRSS");
        limoe::bench::clear_peak();
        std::vector<double> times, cpu_times;
        bb::ForwardStats stats;
        int64_t voxels = 0;
        for (int r = 0; r < reps; ++r) {
          bb::ForwardStats s;
          in.stats = &s;
          auto t0 = Clock::now();
          const double c0 = process_cpu_seconds();
          bb::BackboneOutput out = net->forward(in);
          times.push_back(seconds_since(t0));
          cpu_times.push_back(process_cpu_seconds() - c0);
          stats = s;
          voxels = out.voxel_feats.defined() ? out.voxel_feats.size(0) : 0;
        }
        const double peak = limoe::bench::status_mib("VmHWM");  // process peak RSS during the timed runs
        if (!profile_dir.empty()) {
          // Outside the timed runs: the profiler's bookkeeping costs time of its own.
          fs::create_directories(profile_dir);
          std::string row = name + "_" + (scan.name.find("KITTI") != std::string::npos ? "kitti" : "nuscenes") + "_" +
                            bb::precision_name(prec);
          const fs::path trace = fs::path(profile_dir) / (row + ".trace.json");
          {
            torch::autograd::profiler::RecordProfile guard(trace.string());
            bb::BackboneOutput out = net->forward(in);
          }
          std::fprintf(stderr, "profile: %s\n", trace.c_str());
        }
        std::sort(times.begin(), times.end());
        std::sort(cpu_times.begin(), cpu_times.end());
        const double median = times[times.size() / 2];
        if (prec == bb::Precision::kFloat32) fp32_median = median;
        const double median_cpu = cpu_times[cpu_times.size() / 2];
        const double floor_s = 2.0 * static_cast<double>(stats.multiply_adds) / (rate.wall * 1e9);
        const double floor_cpu = 2.0 * static_cast<double>(stats.multiply_adds) / (rate.cpu * 1e9);
        char speedup[32] = "-";
        if (fp32_median > 0) std::snprintf(speedup, sizeof(speedup), "%.2f", fp32_median / median);
        std::printf("| %s | %lld | %s | %s | %lld | %lld | %.2f | %.0f | %.0f | %.2f | %.0f | %.0f | %.2f | %.0f | %.0f (+%.0f) | %.0f | %s |\n",
                    scan.name.c_str(), static_cast<long long>(scan.points.size(0)), name.c_str(), bb::precision_name(prec),
                    static_cast<long long>(bb::count_parameters(*net)), static_cast<long long>(voxels),
                    stats.multiply_adds / 1e9, floor_s * 1e3, median * 1e3, median / floor_s,
                    floor_cpu * 1e3, median_cpu * 1e3, median_cpu / floor_cpu,
                    stats.kernel_map_seconds * 1e3, peak, peak - rss_before, rate.wall, speedup);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

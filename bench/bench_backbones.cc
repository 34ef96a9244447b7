// bench_backbones: forward latency per scan of the paper-size experts on the real fixture scans,
// with peak memory and the FLOP floor (multiply-adds / dense torch::mm rate of the same run).
// Not for: correctness (tests/backbones/) or training speed.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "backbones/registry.h"
#include "limoe/config/config.h"
#include "limoe/io/openmp_wait.h"
#include "limoe/io/runtime.h"

namespace bb = limoe::backbones;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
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

// VmHWM / VmRSS of this process in MiB; clear_peak() restarts VmHWM from the current RSS.
double status_mib(const std::string& field) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(field + ":", 0) == 0) return std::stod(line.substr(field.size() + 1)) / 1024.0;
  return 0;
}
void clear_peak() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
}

// Dense float32 GEMM rate (GFLOP/s) with a preallocated output (TOOLCHAIN.md pitfall 9).
double mm_gflops() {
  at::Tensor a = torch::randn({8192, 256}), b = torch::randn({256, 256}), c = torch::empty({8192, 256});
  for (int i = 0; i < 3; ++i) torch::mm_out(c, a, b);
  double best = 1e30;
  for (int r = 0; r < 5; ++r) {
    auto t0 = Clock::now();
    for (int i = 0; i < 10; ++i) torch::mm_out(c, a, b);
    best = std::min(best, seconds_since(t0) / 10);
  }
  return 2.0 * 8192 * 256 * 256 / best / 1e9;
}

struct Scan {
  std::string name;
  at::Tensor points;
  std::string frnet_config;  // the range view of that dataset
};

}  // namespace

int main(int argc, char** argv) {
  limoe::io::ensure_passive_openmp_wait(argv);
  int threads = 2, reps = 3;
  std::string only;
  fs::path fixtures = LIMOE_FIXTURES_DIR;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::runtime_error(a + ": missing value");
      return argv[++i];
    };
    if (a == "--threads") threads = std::stoi(next());
    else if (a == "--reps") reps = std::stoi(next());
    else if (a == "--net") only = next();
    else if (a == "--fixtures") fixtures = next();
    else {
      std::cerr << "usage: bench_backbones [--threads 2] [--reps 3] [--net NAME] [--fixtures DIR]\n";
      return a == "--help" ? 0 : 2;
    }
  }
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
  const double gflops = mm_gflops();
  std::printf("threads %d, reps %d, dense torch::mm (8192x256 @ 256x256, mm_out): %.1f GFLOP/s\n",
              threads, reps, gflops);
  std::printf("| scan | points | net | params | voxels | GMAC | floor ms | median ms | ratio | kernel maps ms | peak RSS MiB (+ over start) | mm GFLOP/s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& scan : scans) {
    for (const auto& name : bb::registered_backbones()) {
      if (!only.empty() && name != only) continue;
      const std::string cfg_file = name == "frnet" ? scan.frnet_config : bb::base_config_file(name);
      auto cfg = limoe::config::load_config((fs::path(LIMOE_SOURCE_DIR) / cfg_file).string());
      auto net = bb::build_backbone(cfg);
      net->eval();
      torch::NoGradGuard no_grad;
      bb::BackboneInput in;
      in.points = scan.points;
      in.batch_index = torch::zeros({scan.points.size(0)}, torch::kLong);
      in.batch_size = 1;
      net->forward(in);  // warm-up (allocator, oneDNN primitives)
      // The mm rate is measured again beside each net: on a shared machine the rate of the moment
      // is the honest floor.
      const double rate = mm_gflops();
      const double rss_before = status_mib("VmRSS");
      clear_peak();
      std::vector<double> times;
      bb::ForwardStats stats;
      int64_t voxels = 0;
      for (int r = 0; r < reps; ++r) {
        bb::ForwardStats s;
        in.stats = &s;
        auto t0 = Clock::now();
        bb::BackboneOutput out = net->forward(in);
        times.push_back(seconds_since(t0));
        stats = s;
        voxels = out.voxel_feats.defined() ? out.voxel_feats.size(0) : 0;
      }
      const double peak = status_mib("VmHWM");  // process peak RSS during the timed runs
      std::sort(times.begin(), times.end());
      const double median = times[times.size() / 2];
      const double floor_s = 2.0 * static_cast<double>(stats.multiply_adds) / (rate * 1e9);
      std::printf("| %s | %lld | %s | %lld | %lld | %.2f | %.0f | %.0f | %.2f | %.0f | %.0f (+%.0f) | %.0f |\n",
                  scan.name.c_str(), static_cast<long long>(scan.points.size(0)), name.c_str(),
                  static_cast<long long>(bb::count_parameters(*net)), static_cast<long long>(voxels),
                  stats.multiply_adds / 1e9, floor_s * 1e3, median * 1e3, median / floor_s,
                  stats.kernel_map_seconds * 1e3, peak, peak - rss_before, rate);
      std::fflush(stdout);
    }
  }
  return 0;
}

// bench_corruptions: milliseconds per scan of each of the 24 Robo3D settings (8 corruptions x 3
// severities) on the real SemanticKITTI fixture scan (seq 00 frame 0, 124 668 points, no ring ids
// so rings are recovered as for any KITTI scan), plus the one-time cost of the fog tables and the
// snowflake planes, which are cached per process.
// Not for: correctness (tests/limoe/corrupt/) or dataset-writing throughput (file I/O bound).
#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <memory>
#include <string>
#include <vector>

#include "limoe/corrupt/corruption_registry.h"
#include "limoe/corrupt/fog_tables.h"
#include "limoe/corrupt/laser_calibration.h"
#include "limoe/corrupt/snow.h"
#include "limoe/corrupt/snow_particles.h"
#include "limoe/data/kitti_reader.h"
#include "limoe/data/label_map.h"
#include "limoe/io/process_setup.h"
#include "limoe/data/point_file.h"

namespace cr = limoe::corrupt;

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// CPU time of this thread [ms]: on a shared machine it is far less noisy than wall time.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

}  // namespace

int main(int argc, char** argv) {
  limoe::io::prepare_process(argv);
  int repeats = 5;
  int threads = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--repeats" && i + 1 < argc) {
      repeats = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--threads" && i + 1 < argc) {
      threads = std::max(1, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr, "usage: %s [--repeats N] [--threads T]\n", argv[0]);
      return a == "--help" ? 0 : 2;
    }
  }
  at::set_num_threads(threads);
  try {
    const std::string dir = std::string(LIMOE_FIXTURES_DIR) + "/squeezesegv3/sample_data/sequences/00/velodyne";
    auto labels = std::make_shared<const limoe::data::LabelMap>(limoe::data::LabelMap::load("semantickitti"));
    limoe::data::Scan scan = limoe::data::read_kitti_scan(dir + "/000000.bin");
    scan.labels = labels->map(limoe::data::read_semantic_kitti_labels(dir + "/000000.label", scan.num_points()), dir);
    auto ctx = cr::CorruptionContext::semantickitti(labels);
    ctx.laser_calibration = std::make_shared<const cr::LaserCalibration>(cr::read_laser_calibration(
        std::string(LIMOE_FIXTURES_DIR) + "/robo3d/create/semantickitti_c/snow/calib/20171102_64E_S3.yaml"));

    std::printf("scan: %s (%lld points), at::get_num_threads() = %d, repeats = %d (median)\n", dir.c_str(),
                static_cast<long long>(scan.num_points()), at::get_num_threads(), repeats);
    // One-time costs (cached afterwards).
    auto t0 = Clock::now();
    for (double alpha : {0.0, 0.005, 0.01, 0.02, 0.03, 0.06}) cr::fog_table(alpha);
    std::printf("one-time: fog tables for 6 alphas: %.1f ms\n", ms_since(t0));
    for (cr::Severity s : cr::all_severities()) {
      const cr::SnowParams p = cr::snow_params(cr::Benchmark::kSemanticKittiC, s);
      t0 = Clock::now();
      const auto planes = cr::particle_patterns(cr::snow_occupancy(p.snowfall_rate, p.terminal_velocity),
                                                cr::snowfall_to_rainfall_rate(p.snowfall_rate, p.terminal_velocity),
                                                p.num_patterns, p.pattern_seed, p.domain_radius);
      size_t flakes = 0;
      for (const auto& pl : *planes) flakes += pl.size();
      std::printf("one-time: snow %-8s 64 flake planes, %zu flakes: %.1f ms\n", cr::severity_name(s).c_str(), flakes,
                  ms_since(t0));
    }

    std::printf("\n%-16s %-9s %10s %10s %10s %10s   %s\n", "corruption", "severity", "wall ms", "cpu ms", "points",
                "ignored", "parameters");
    double total = 0, total_cpu = 0;
    for (const std::string& name : cr::corruption_names()) {
      for (cr::Severity s : cr::all_severities()) {
        std::vector<double> times, cpu;
        cr::TrackedScan out;
        for (int r = 0; r < repeats; ++r) {
          t0 = Clock::now();
          const double c0 = thread_cpu_ms();
          out = cr::apply_corruption_tracked(name, scan, s, 1205 + r, ctx);
          cpu.push_back(thread_cpu_ms() - c0);
          times.push_back(ms_since(t0));
        }
        std::sort(times.begin(), times.end());
        std::sort(cpu.begin(), cpu.end());
        const double med = times[times.size() / 2], med_cpu = cpu[cpu.size() / 2];
        total += med;
        total_cpu += med_cpu;
        const long long moved = out.moved.sum().item<int64_t>();
        std::printf("%-16s %-9s %10.2f %10.2f %10lld %10lld   %s\n", name.c_str(), cr::severity_name(s).c_str(), med, med_cpu,
                    static_cast<long long>(out.scan.num_points()), moved,
                    cr::describe_setting(name, s, cr::Benchmark::kSemanticKittiC).c_str());
      }
    }
    std::printf("\nall 24 settings: %.1f ms wall, %.1f ms cpu per scan (sums of medians); points/ignored: last repeat\n",
                total, total_cpu);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_corruptions: %s\n", e.what());
    return 1;
  }
  return 0;
}

// `limoe_train bench data`: synthetic generation time and reader throughput (figures, not tests).
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "limoe/data/kitti_reader.h"
#include "limoe/data/synthetic/world.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/output_guard.h"
#include "limoe/io/runtime.h"
#include "tools/commands.h"

namespace limoe::tools {
namespace {

struct BenchDataArgs {
  int64_t scans = 100;
  std::string preset = "nuscenes-like";
  std::string out;  // "" = a temporary folder, removed afterwards
  int repeats = 3;
  bool force = false;
};

constexpr const char* kBenchMarker = "limoe_bench_data.txt";

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void run_bench_data(const BenchDataArgs& a) {
  namespace fs = std::filesystem;
  const bool temp = a.out.empty();
  const fs::path root = temp ? fs::temp_directory_path() / ("limoe_bench_data_" + std::to_string(::getpid())) : fs::path(a.out);
  // The folder is removed and rewritten: only a new one, an empty one, an earlier bench output
  // (its marker file) or, with --force, any folder.
  if (!temp) io::refuse_foreign_output_folder("--out", a.out, kBenchMarker, "limoe_train bench data", a.force);
  fs::remove_all(root);
  std::cout << io::runtime_summary();
  data::SyntheticOptions o = data::SyntheticOptions::from_preset(a.preset);
  o.num_cameras = 1;
  o.image_width = 448;
  o.image_height = 224;

  auto t0 = std::chrono::steady_clock::now();
  data::write_kitti_layout(o, root.string(), a.scans, "00");
  if (!temp) io::write_text_atomically((root / kBenchMarker).string(), "written by limoe_train bench data\n");
  const double gen_s = seconds_since(t0);

  data::KittiOptions ko;
  ko.root = root.string();
  ko.label_map = "synthetic";
  ko.cameras = {};
  data::KittiDataset ds(ko);
  double best_read = 1e30;
  int64_t points = 0;
  uintmax_t bytes = 0;
  for (const auto& e : fs::recursive_directory_iterator(root / "sequences" / "00" / "velodyne")) bytes += e.file_size();
  for (const auto& e : fs::recursive_directory_iterator(root / "sequences" / "00" / "labels")) bytes += e.file_size();
  for (int r = 0; r < a.repeats; ++r) {
    auto t1 = std::chrono::steady_clock::now();
    points = 0;
    for (size_t i = 0; i < ds.size(); ++i) points += ds.get(i).num_points();
    best_read = std::min(best_read, seconds_since(t1));
  }
  std::cout << std::fixed << std::setprecision(2);
  std::cout << "generate " << a.scans << " " << a.preset << " scans + 1 camera 448x224 (kitti layout): " << gen_s
            << " s (" << (static_cast<double>(a.scans) / gen_s) << " scans/s)\n";
  std::cout << "kitti reader (points + labels, no images), best of " << a.repeats << ": " << best_read << " s, "
            << (static_cast<double>(ds.size()) / best_read) << " scans/s, "
            << (static_cast<double>(bytes) / 1e6 / best_read) << " MB/s, " << points / static_cast<int64_t>(ds.size())
            << " points/scan\n";
  if (temp) fs::remove_all(root);
}

}  // namespace

void register_bench_commands(CLI::App& app, GlobalOptions& global) {
  CLI::App* bench = app.add_subcommand("bench", "Benchmarks that print figures (see docs/benchmarks.md)");
  bench->require_subcommand(1);
  auto args = std::make_shared<BenchDataArgs>();
  CLI::App* d = bench->add_subcommand("data", "Synthetic generation time and KITTI reader throughput");
  d->add_option("--scans", args->scans, "Scans to generate")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  d->add_option("--preset", args->preset, "Synthetic preset")->capture_default_str();
  d->add_option("--out", args->out, "Keep the generated dataset here (default: temporary folder; replaced on each run)");
  d->add_option("--repeats", args->repeats, "Read passes (best is reported)")->capture_default_str()->check(CLI::Range(1, 1000));
  d->add_flag("--force", args->force, "Replace a non-empty --out folder that is not an earlier bench output");
  d->callback([args, &global] { global.action = [args] { run_bench_data(*args); }; });
}

}  // namespace limoe::tools

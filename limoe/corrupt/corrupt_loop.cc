// The layout-independent corrupted-dataset loop: each scan is read once and corrupted in every
// setting; workers take scans in turn and merge their per-setting counts at the end.
#include "limoe/corrupt/corrupt_loop.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "limoe/corrupt/corruption_registry.h"
#include "limoe/corrupt/laser_calibration.h"

namespace limoe::corrupt {
namespace fs = std::filesystem;

CorruptSettings checked_settings(const CorruptOptions& options) {
  if (options.output_root.empty()) throw std::invalid_argument("corrupt: output folder is empty");
  if (fs::exists(options.input_root) && fs::exists(options.output_root) &&
      fs::equivalent(options.input_root, options.output_root))
    throw std::invalid_argument("corrupt: output folder " + options.output_root + " is the input folder");
  CorruptSettings s;
  s.names = options.corruptions.empty() ? corruption_names() : options.corruptions;
  for (const auto& name : s.names) find_corruption(name);  // reject unknown names before any work
  s.severities = options.severities.empty() ? all_severities() : options.severities;
  return s;
}

CorruptionContext run_context(const CorruptOptions& options, std::shared_ptr<const data::LabelMap> labels) {
  CorruptionContext context = options.benchmark == Benchmark::kNuScenesC ? CorruptionContext::nuscenes(labels)
                                                                          : CorruptionContext::semantickitti(labels);
  context.num_rings = options.num_rings;
  if (!options.laser_calibration.empty())
    context.laser_calibration = std::make_shared<const LaserCalibration>(read_laser_calibration(options.laser_calibration));
  return context;
}

int64_t scans_to_corrupt(const CorruptOptions& options, size_t dataset_size) {
  const auto size = static_cast<int64_t>(dataset_size);
  return options.max_scans < 0 ? size : std::min<int64_t>(options.max_scans, size);
}

nlohmann::json manifest_common(const CorruptOptions& options, const CorruptSettings& settings,
                               const data::LabelMap& labels, int64_t ignore_raw, int64_t scans) {
  nlohmann::json m;
  m["input_root"] = options.input_root;
  m["benchmark"] = benchmark_name(options.benchmark);
  m["seed"] = options.seed;
  m["label_map"] = labels.name;
  m["label_map_path"] = labels.path;  // for maps that are not found by name
  m["ignore_raw_id"] = ignore_raw;
  m["laser_calibration"] = options.laser_calibration;
  m["scans"] = scans;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& name : settings.names)
    for (Severity s : settings.severities)
      list.push_back({{"corruption", name},
                      {"severity", severity_name(s)},
                      {"parameters", describe_setting(name, s, options.benchmark)},
                      {"root", setting_root(options.output_root, name, s)}});
  m["settings"] = list;
  return m;
}

CorruptSummary run_corrupt_loop(const CorruptOptions& options, const CorruptSettings& settings,
                                const CorruptionContext& context, int64_t total, int64_t ignore_raw,
                                const std::function<SourceScan(int64_t i)>& source, const ScanWriter& write) {
  CorruptSummary summary;
  summary.scans = total;
  summary.ignore_raw_id = ignore_raw;
  for (const auto& name : settings.names)
    for (Severity s : settings.severities) summary.settings.push_back({name, s, 0, 0, 0, 0});

  std::mutex mutex;  // guards summary, failure and progress
  std::atomic<int64_t> next{0}, done{0};
  std::exception_ptr failure;
  std::atomic<bool> failed{false};
  const auto work = [&]() {
    std::vector<SettingSummary> local(summary.settings.size());
    try {
      for (int64_t i = next++; i < total && !failed; i = next++) {
        const SourceScan in = source(i);
        data::Scan scan;
        at::Tensor raw;  // [N] int64 raw label ids
        bool loaded = false;
        size_t k = 0;
        for (const auto& name : settings.names) {
          for (Severity s : settings.severities) {
            SettingSummary& st = local[k++];
            const fs::path out = setting_root(options.output_root, name, s);
            const std::string points_out = (out / in.points_file).string();
            const std::string labels_out = (out / in.labels_file).string();
            if (options.skip_existing && fs::exists(points_out) && fs::exists(labels_out)) continue;
            if (!loaded) {
              in.load(scan, raw);
              loaded = true;
            }
            const TrackedScan t = apply_corruption_tracked(name, scan, s, scan_seed(options.seed, name, s, in.id), context);
            const int64_t m = t.scan.num_points();
            std::vector<int64_t> raw_ids(static_cast<size_t>(m));
            const int64_t* src = t.source.data_ptr<int64_t>();
            const bool* mv = t.moved.data_ptr<bool>();
            const int64_t* r = raw.data_ptr<int64_t>();
            int64_t relabelled = 0;
            for (int64_t j = 0; j < m; ++j) {
              raw_ids[static_cast<size_t>(j)] = mv[j] ? ignore_raw : r[src[j]];
              relabelled += mv[j] ? 1 : 0;
            }
            write(t.scan, raw_ids, points_out, labels_out);
            st.scans += 1;
            st.points_in += scan.num_points();
            st.points_out += m;
            st.points_relabelled += relabelled;
          }
        }
        const int64_t finished = ++done;
        if (options.progress) {
          std::lock_guard<std::mutex> lock(mutex);
          options.progress(CorruptProgress{finished, total, in.id});
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!failure) failure = std::current_exception();
      failed = true;
    }
    std::lock_guard<std::mutex> lock(mutex);
    for (size_t k = 0; k < local.size(); ++k) {
      summary.settings[k].scans += local[k].scans;
      summary.settings[k].points_in += local[k].points_in;
      summary.settings[k].points_out += local[k].points_out;
      summary.settings[k].points_relabelled += local[k].points_relabelled;
    }
  };
  const int64_t threads = std::max<int64_t>(1, std::min<int64_t>(options.threads, std::max<int64_t>(total, 1)));
  std::vector<std::thread> pool;
  for (int64_t t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (failure) std::rethrow_exception(failure);
  return summary;
}

}  // namespace limoe::corrupt

// nuScenes-C writer: per key frame read once, corrupt in every setting, write .pcd.bin + lidarseg.
#include "limoe/corrupt/corrupt_nuscenes.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "limoe/corrupt/corruption_registry.h"
#include "limoe/corrupt/laser_calibration.h"
#include "limoe/data/dataset.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/data/point_file.h"
#include "limoe/io/atomic_file.h"

namespace limoe::corrupt {
namespace fs = std::filesystem;
namespace {

std::string only_version(const fs::path& root) {
  std::vector<std::string> found;
  if (fs::is_directory(root))
    for (const auto& e : fs::directory_iterator(root))
      if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0) found.push_back(e.path().filename().string());
  if (found.size() != 1)
    throw std::runtime_error(root.string() + ": expected exactly one v1.0-* table folder, found " +
                             std::to_string(found.size()) + " (choose one with --version)");
  return found[0];
}

// `path` relative to `root` (both absolute or both relative to the same place); throws when it
// is not inside.
fs::path relative_inside(const fs::path& path, const fs::path& root) {
  const fs::path rel = fs::relative(fs::absolute(path), fs::absolute(root));
  if (rel.empty() || *rel.begin() == "..") throw std::runtime_error(path.string() + ": not inside the dataset root " + root.string());
  return rel;
}

}  // namespace

CorruptSummary write_corrupted_nuscenes(const CorruptOptions& options) {
  if (options.output_root.empty()) throw std::invalid_argument("corrupt: output folder is empty");
  if (fs::exists(options.input_root) && fs::exists(options.output_root) &&
      fs::equivalent(options.input_root, options.output_root))
    throw std::invalid_argument("corrupt: output folder " + options.output_root + " is the input folder");
  const std::vector<std::string> names = options.corruptions.empty() ? corruption_names() : options.corruptions;
  for (const auto& name : names) find_corruption(name);
  const std::vector<Severity> severities = options.severities.empty() ? all_severities() : options.severities;

  const fs::path root(options.input_root);
  data::NuScenesOptions no;
  no.root = options.input_root;
  no.version = options.version.empty() ? only_version(root) : options.version;
  no.label_map = input_label_map(options, "nuscenes");
  no.cameras = {};
  no.load_images = false;
  no.load_labels = true;
  const data::NuScenesDataset dataset(no);
  auto labels = std::make_shared<const data::LabelMap>(dataset.label_map());
  const int64_t ignore_raw = ignore_raw_label(*labels);
  if (ignore_raw > 255)
    throw std::runtime_error("label map '" + labels->name + "': ignore raw id " + std::to_string(ignore_raw) +
                             " does not fit a uint8 lidarseg file");
  CorruptionContext context = options.benchmark == Benchmark::kNuScenesC ? CorruptionContext::nuscenes(labels)
                                                                          : CorruptionContext::semantickitti(labels);
  context.num_rings = options.num_rings;
  if (!options.laser_calibration.empty())
    context.laser_calibration = std::make_shared<const LaserCalibration>(read_laser_calibration(options.laser_calibration));

  const int64_t total = options.max_scans < 0 ? static_cast<int64_t>(dataset.size())
                                              : std::min<int64_t>(options.max_scans, static_cast<int64_t>(dataset.size()));
  CorruptSummary summary;
  summary.scans = total;
  summary.ignore_raw_id = ignore_raw;
  for (const auto& name : names)
    for (Severity s : severities) summary.settings.push_back({name, s, 0, 0, 0, 0});

  // Tables (and dataset.json) first: every setting is a complete dataset even before its scans.
  const fs::path tables = root / no.version;
  {
    nlohmann::json m;
    m["format"] = "limoe corrupted dataset (nuScenes-C layout)";
    m["layout"] = "nuscenes";
    m["version"] = no.version;
    m["input_root"] = options.input_root;
    m["benchmark"] = benchmark_name(options.benchmark);
    m["seed"] = options.seed;
    m["label_map"] = labels->name;
    m["label_map_path"] = labels->path;  // for maps that are not found by name
    m["ignore_raw_id"] = ignore_raw;
    m["laser_calibration"] = options.laser_calibration;
    m["scans"] = total;
    nlohmann::json settings = nlohmann::json::array();
    for (const auto& name : names)
      for (Severity s : severities) {
        const fs::path out = setting_root(options.output_root, name, s);
        for (const auto& e : fs::directory_iterator(tables))
          if (e.is_regular_file() && e.path().extension() == ".json")
            io::write_text_atomically((out / no.version / e.path().filename()).string(), io::read_file(e.path().string()));
        if (fs::exists(root / data::kDatasetManifest))
          io::write_text_atomically((out / data::kDatasetManifest).string(), io::read_file((root / data::kDatasetManifest).string()));
        settings.push_back({{"corruption", name},
                            {"severity", severity_name(s)},
                            {"parameters", describe_setting(name, s, options.benchmark)},
                            {"root", out.string()}});
      }
    m["settings"] = settings;
    io::write_text_atomically((fs::path(options.output_root) / "corruptions.json").string(), m.dump(2) + "\n");
  }

  std::mutex mutex;
  std::atomic<int64_t> next{0}, done{0};
  std::exception_ptr failure;
  std::atomic<bool> failed{false};
  const auto work = [&]() {
    std::vector<SettingSummary> local(summary.settings.size());
    try {
      for (int64_t i = next++; i < total && !failed; i = next++) {
        const data::NuScenesFrame frame = dataset.frame(static_cast<size_t>(i));
        if (frame.lidarseg_path.empty())
          throw std::runtime_error(frame.lidar_path + ": key frame " + frame.sample_token +
                                   " has no lidarseg labels; nuScenes-C needs them");
        const fs::path rel_bin = relative_inside(frame.lidar_path, root);
        const fs::path rel_seg = relative_inside(frame.lidarseg_path, root);
        data::Scan scan;
        at::Tensor raw;
        bool loaded = false;
        size_t k = 0;
        for (const auto& name : names) {
          for (Severity s : severities) {
            SettingSummary& st = local[k++];
            const fs::path out = setting_root(options.output_root, name, s);
            const std::string bin_out = (out / rel_bin).string(), seg_out = (out / rel_seg).string();
            if (options.skip_existing && fs::exists(bin_out) && fs::exists(seg_out)) continue;
            if (!loaded) {
              scan = dataset.get(static_cast<size_t>(i));
              raw = data::read_uint8_labels(frame.lidarseg_path, scan.num_points());
              loaded = true;
            }
            const TrackedScan t = apply_corruption_tracked(name, scan, s, scan_seed(options.seed, name, s, frame.sample_token), context);
            const int64_t m = t.scan.num_points();
            const at::Tensor pts = t.scan.points.contiguous();
            const at::Tensor ring = t.scan.ring.defined() ? t.scan.ring.to(at::kLong).contiguous() : at::zeros({m}, at::kLong);
            std::vector<float> rows(static_cast<size_t>(m) * 5);
            std::vector<uint8_t> seg(static_cast<size_t>(m));
            const float* p = pts.data_ptr<float>();
            const int64_t* rg = ring.data_ptr<int64_t>();
            const int64_t* src = t.source.data_ptr<int64_t>();
            const bool* mv = t.moved.data_ptr<bool>();
            const int64_t* r = raw.data_ptr<int64_t>();
            int64_t relabelled = 0;
            for (int64_t j = 0; j < m; ++j) {
              for (int c = 0; c < 4; ++c) rows[static_cast<size_t>(5 * j + c)] = p[4 * j + c];
              rows[static_cast<size_t>(5 * j + 4)] = static_cast<float>(rg[j]);
              seg[static_cast<size_t>(j)] = static_cast<uint8_t>(mv[j] ? ignore_raw : r[src[j]]);
              relabelled += mv[j] ? 1 : 0;
            }
            io::write_file_atomically(bin_out, [&](std::ostream& os) {
              os.write(reinterpret_cast<const char*>(rows.data()), static_cast<std::streamsize>(rows.size() * sizeof(float)));
            });
            io::write_file_atomically(seg_out, [&](std::ostream& os) {
              os.write(reinterpret_cast<const char*>(seg.data()), static_cast<std::streamsize>(seg.size()));
            });
            st.scans += 1;
            st.points_in += scan.num_points();
            st.points_out += m;
            st.points_relabelled += relabelled;
          }
        }
        const int64_t finished = ++done;
        if (options.progress) {
          std::lock_guard<std::mutex> lock(mutex);
          options.progress(CorruptProgress{finished, total, frame.sample_token});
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

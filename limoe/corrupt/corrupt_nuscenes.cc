// nuScenes-C writer: per key frame read once, corrupt in every setting, write .pcd.bin + lidarseg.
#include "limoe/corrupt/corrupt_nuscenes.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <stdexcept>

#include "limoe/corrupt/corrupt_loop.h"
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
  const CorruptSettings settings = checked_settings(options);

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
  const CorruptionContext context = run_context(options, labels);
  const int64_t total = scans_to_corrupt(options, dataset.size());

  // Tables (and dataset.json) first: every setting is a complete dataset even before its scans.
  const fs::path tables = root / no.version;
  for (const auto& name : settings.names)
    for (Severity s : settings.severities) {
      const fs::path out = setting_root(options.output_root, name, s);
      for (const auto& e : fs::directory_iterator(tables))
        if (e.is_regular_file() && e.path().extension() == ".json")
          io::write_text_atomically((out / no.version / e.path().filename()).string(), io::read_file(e.path().string()));
      if (fs::exists(root / data::kDatasetManifest))
        io::write_text_atomically((out / data::kDatasetManifest).string(), io::read_file((root / data::kDatasetManifest).string()));
    }
  nlohmann::json m = manifest_common(options, settings, *labels, ignore_raw, total);
  m["format"] = "limoe corrupted dataset (nuScenes-C layout)";
  m["layout"] = "nuscenes";
  m["version"] = no.version;
  io::write_text_atomically((fs::path(options.output_root) / "corruptions.json").string(), m.dump(2) + "\n");

  const auto source = [&](int64_t i) {
    const data::NuScenesFrame frame = dataset.frame(static_cast<size_t>(i));
    if (frame.lidarseg_path.empty())
      throw std::runtime_error(frame.lidar_path + ": key frame " + frame.sample_token +
                               " has no lidarseg labels; nuScenes-C needs them");
    SourceScan in;
    in.id = frame.sample_token;
    in.points_file = relative_inside(frame.lidar_path, root);
    in.labels_file = relative_inside(frame.lidarseg_path, root);
    in.load = [&dataset, i, seg = frame.lidarseg_path](data::Scan& scan, at::Tensor& raw) {
      scan = dataset.get(static_cast<size_t>(i));
      raw = data::read_uint8_labels(seg, scan.num_points());
    };
    return in;
  };
  // .pcd.bin: N x 5 float32 (x, y, z, intensity, ring of the source point); lidarseg: uint8 per point.
  const auto write = [](const data::Scan& scan, const std::vector<int64_t>& raw_ids, const std::string& points_path,
                        const std::string& labels_path) {
    const int64_t m = scan.num_points();
    const at::Tensor pts = scan.points.contiguous();
    const at::Tensor ring = scan.ring.defined() ? scan.ring.to(at::kLong).contiguous() : at::zeros({m}, at::kLong);
    std::vector<float> rows(static_cast<size_t>(m) * 5);
    std::vector<uint8_t> seg(raw_ids.begin(), raw_ids.end());
    const float* p = pts.data_ptr<float>();
    const int64_t* rg = ring.data_ptr<int64_t>();
    for (int64_t j = 0; j < m; ++j) {
      for (int c = 0; c < 4; ++c) rows[static_cast<size_t>(5 * j + c)] = p[4 * j + c];
      rows[static_cast<size_t>(5 * j + 4)] = static_cast<float>(rg[j]);
    }
    io::write_file_atomically(points_path, [&](std::ostream& os) {
      os.write(reinterpret_cast<const char*>(rows.data()), static_cast<std::streamsize>(rows.size() * sizeof(float)));
    });
    io::write_file_atomically(labels_path, [&](std::ostream& os) {
      os.write(reinterpret_cast<const char*>(seg.data()), static_cast<std::streamsize>(seg.size()));
    });
  };
  return run_corrupt_loop(options, settings, context, total, ignore_raw, source, write);
}

}  // namespace limoe::corrupt

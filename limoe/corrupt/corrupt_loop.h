// The part of a corrupted-dataset run that does not depend on the layout: checked settings, the
// shared manifest fields, and the worker loop over scans x settings with progress and summary.
// Not for: reading or writing a layout's files (corrupt_dataset.cc, corrupt_nuscenes.cc do that).
#pragma once

#include <ATen/core/Tensor.h>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "limoe/corrupt/corrupt_dataset.h"
#include "limoe/corrupt/corruption.h"
#include "limoe/data/label_map.h"
#include "limoe/data/scan.h"

namespace limoe::corrupt {

// The corruptions and severities a run writes, in the order of the summary and the manifest.
struct CorruptSettings {
  std::vector<std::string> names;
  std::vector<Severity> severities;
};

// options.corruptions / severities (empty = all), checked together with the output folder
// (set, not the input) before any scan is read; unknown corruption names throw.
CorruptSettings checked_settings(const CorruptOptions& options);

// The corruption context of a run: the benchmark's parameter table, ring count and the laser
// calibration file when one is given.
CorruptionContext run_context(const CorruptOptions& options, std::shared_ptr<const data::LabelMap> labels);

// How many scans of a dataset of `dataset_size` the run corrupts (options.max_scans).
int64_t scans_to_corrupt(const CorruptOptions& options, size_t dataset_size);

// The manifest keys both layouts write (benchmark, seed, label map, ignore id, scans and one
// "settings" entry per setting); the caller adds its layout's keys and writes it.
nlohmann::json manifest_common(const CorruptOptions& options, const CorruptSettings& settings,
                               const data::LabelMap& labels, int64_t ignore_raw, int64_t scans);

// One source scan as its layout names it.
struct SourceScan {
  std::string id;                       // seeds its random streams and names it in progress
  std::filesystem::path points_file;   // output files, relative to a setting root
  std::filesystem::path labels_file;
  // The scan and its raw label ids ([N] int64); called only when some setting still needs it.
  std::function<void(data::Scan& scan, at::Tensor& raw)> load;
};

// Writes one corrupted scan: `raw_ids` holds each output point's raw label id (the ignore id
// where the corruption moved or made the point). Must be safe to call from several threads.
using ScanWriter = std::function<void(const data::Scan& corrupted, const std::vector<int64_t>& raw_ids,
                                      const std::string& points_path, const std::string& labels_path)>;

// Corrupts scans 0..total-1 (`source(i)` describes scan i) in every setting on options.threads
// workers, writing through `write` under setting_root(...) unless options.skip_existing finds
// both files; reports options.progress after every scan. The first error stops every worker
// and is rethrown.
CorruptSummary run_corrupt_loop(const CorruptOptions& options, const CorruptSettings& settings,
                                const CorruptionContext& context, int64_t total, int64_t ignore_raw,
                                const std::function<SourceScan(int64_t i)>& source, const ScanWriter& write);

}  // namespace limoe::corrupt

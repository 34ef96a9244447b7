// Writes corrupted copies of a SemanticKITTI-layout dataset the way SemanticKITTI-C is laid out:
// <out>/<corruption>/<severity>/sequences/SS/{velodyne,labels}/NNNNNN.{bin,label}; nuScenes-layout
// inputs go to corrupt_nuscenes.h. Not for: reading corrupted sets back (open_dataset on
// <out>/<corruption>/<severity>).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "limoe/corrupt/corruption.h"
#include "limoe/data/label_map.h"

namespace limoe::corrupt {

struct CorruptProgress {
  int64_t scans_done = 0;   // source scans finished (each written in every chosen setting)
  int64_t scans_total = 0;
  std::string last_scan;    // id of the scan just finished, e.g. "08/000123"
};

struct CorruptOptions {
  std::string input_root;                       // folder holding sequences/
  std::vector<std::string> sequences = {"08"};  // SemanticKITTI-C uses the val sequence; empty = all
  std::string velodyne_dir = "velodyne";
  std::string label_dir = "labels";             // e.g. "velodyne" when labels sit beside the scans
  std::string label_map;                        // name or JSON path; "" = the layout's default
  std::string layout = "auto";                  // auto | kitti | nuscenes (auto: v1.0-* without sequences/)
  std::string version;                          // nuscenes: table folder; "" = the only v1.0-*
  std::string output_root;
  std::vector<std::string> corruptions;         // names (corruption_names()); empty = all 8
  std::vector<Severity> severities;             // empty = all 3
  Benchmark benchmark = Benchmark::kSemanticKittiC;
  uint64_t seed = 1205;                         // Robo3D's seed; each scan/setting gets its own stream
  std::string laser_calibration;                // HDL-64E YAML for snow; empty = no focal correction
  int64_t num_rings = 64;                       // ring recovery for scans without ring ids
  int64_t max_scans = -1;                       // < 0: all scans; else the first max_scans
  int64_t threads = 1;                          // worker threads (scans are independent)
  bool skip_existing = false;                   // keep outputs whose .bin and .label both exist
  std::function<void(const CorruptProgress&)> progress;  // called after every scan (serialised)
};

struct SettingSummary {
  std::string corruption;
  Severity severity = Severity::kLight;
  int64_t scans = 0;
  int64_t points_in = 0;
  int64_t points_out = 0;
  int64_t points_relabelled = 0;  // points written with the ignore raw id by the corruption
};

struct CorruptSummary {
  int64_t scans = 0;
  int64_t ignore_raw_id = 0;
  std::vector<SettingSummary> settings;  // in corruption_names() x severity order
};

// Corrupts every selected scan in every selected setting (a nuScenes layout: see
// write_corrupted_nuscenes). Label files keep each surviving point's
// original raw id (label & 0xFFFF, as SemanticKITTI-C); corrupted points get ignore_raw_label().
// Every file is written atomically; a manifest "<out>/corruptions.json" lists the settings,
// parameters and seed. Throws naming the file on any I/O or format error.
CorruptSummary write_corrupted_dataset(const CorruptOptions& options);

// The label map a corrupt run uses when options.label_map is empty: <root>/dataset.json's
// "label_map" when present, else `layout_default` ("semantickitti" / "nuscenes").
std::string input_label_map(const CorruptOptions& options, const std::string& layout_default);

// The smallest raw id that the label map sends to ignore (0 "unlabeled" for SemanticKITTI);
// throws naming the map when none does.
int64_t ignore_raw_label(const data::LabelMap& labels);

// The random stream of one scan in one setting: independent of scan order and thread count.
uint64_t scan_seed(uint64_t seed, const std::string& corruption, Severity severity, const std::string& scan_id);

// <out>/<corruption>/<severity>: the dataset root of one setting (holds sequences/).
std::string setting_root(const std::string& output_root, const std::string& corruption, Severity severity);

}  // namespace limoe::corrupt

// SemanticKITTI-layout datasets (sequences/SS/{velodyne,labels,image_2,calib.txt}) into Scans.
// Not for: nuScenes (nuscenes_reader.h), writing datasets (synthetic world) or splits.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "limoe/data/kitti_calib.h"
#include "limoe/data/label_map.h"
#include "limoe/data/rigid_transform.h"
#include "limoe/data/scan.h"
#include "limoe/data/sweeps.h"

namespace limoe::data {

struct KittiOptions {
  std::string root;                               // folder holding sequences/
  std::vector<std::string> sequences;             // e.g. {"00"}; empty = all present
  std::string velodyne_dir = "velodyne";
  std::string label_dir = "labels";               // some sets keep labels next to scans: "velodyne"
  std::string label_map = "semantickitti";        // name or JSON path (LabelMap::load)
  bool load_labels = true;                        // a missing label file is then an error
  std::vector<std::string> cameras = {"image_2"}; // empty = none; image_3 uses P3
  bool load_images = true;                        // else only calibration + size (from the header)
  bool recover_rings = false;                     // fill Scan.ring with recover_rings()
  int64_t num_rings = 64;                         // for recover_rings
};

// A SemanticKITTI-style dataset. The constructor lists scans and checks folders, label files and
// calibration up front, so a bad layout fails before training starts; get() reads one scan.
class KittiDataset {
 public:
  explicit KittiDataset(KittiOptions options);

  size_t size() const { return items_.size(); }
  std::string id(size_t i) const;                 // "00/000123"
  std::string scan_path(size_t i) const;
  // Points, train-id labels (when load_labels), cameras with K and lidar_to_cam (and the image
  // and class mask when load_images). Throws naming the file for any bad input.
  Scan get(size_t i) const;
  const LabelMap& label_map() const { return label_map_; }
  const KittiOptions& options() const { return options_; }
  const KittiCalib& calibration(const std::string& sequence) const;

  // The scan `step` places after scan i in the same sequence (scans sorted by file name), or
  // nullopt past the sequence's ends.
  std::optional<size_t> neighbour(size_t i, int64_t step) const;
  // Scan i's points and up to `count` earlier scans of its sequence, each moved into scan i's
  // LiDAR frame by the sequence's poses (poses.txt: cam0 of frame k -> cam0 of frame 0, 3x4 a
  // line; the LiDAR pose is inv(Tr)·P_k·Tr with calib.txt's Tr), time lag from times.txt (seconds
  // a line) or 0.1 s per frame without it. count > 0 on a sequence without poses.txt throws
  // naming the missing file.
  MultiSweep sweeps(size_t i, int64_t count) const;
  // LiDAR -> world (frame 0's LiDAR) pose of scan i, when its sequence has poses.txt.
  std::optional<Mat4> lidar_pose(size_t i) const;

 private:
  struct Item {
    std::string sequence;
    std::string stem;  // "000123"
    std::string bin_path;
  };
  // poses.txt / times.txt of one sequence (empty when the file is absent).
  struct Motion {
    std::string poses_path;          // where poses.txt is (or would be)
    std::vector<Mat4> lidar_poses;   // by frame number (the scan's stem)
    std::vector<double> times;       // seconds, by frame number
  };
  double frame_time(const Motion& m, size_t frame) const;
  const Item& item(size_t i) const;

  KittiOptions options_;
  LabelMap label_map_;
  std::vector<Item> items_;
  std::vector<std::pair<std::string, KittiCalib>> calibs_;  // per sequence, when cameras are used
  std::vector<std::pair<std::string, Motion>> motions_;     // per sequence
  const Motion& motion(const std::string& sequence) const;
};

// Points only ([N, 4] float32 x, y, z, remission), for inspecting a single .bin file.
Scan read_kitti_scan(const std::string& bin_path);

// Camera `name` (image_0..3) of a KITTI frame whose image is `image_path`; reads the image (and
// its "<stem>.mask.png" mapped through `labels`, when present) if load_image, else only its size.
Camera make_kitti_camera(const std::string& name, const std::string& image_path, const KittiCalib& calib,
                         bool load_image, const LabelMap& labels);

}  // namespace limoe::data

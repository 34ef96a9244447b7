// A thread-safe cache of SLIC superpixels per (scan, camera), so SLIC runs once per image across
// epochs (in memory, and optionally in a folder of 16-bit PNGs shared between runs, like SLidR's
// precomputed superpixel files). Not for: computing superpixels (limoe/geometry/superpixels.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <utility>

#include "limoe/geometry/superpixels.h"

namespace limoe::stages {

class SuperpixelCache {
 public:
  // folder: "" = memory only. The file names carry the SLIC options and the image size, so one
  // folder can hold the segments of several settings.
  SuperpixelCache(std::string folder, geometry::SuperpixelOptions options, int64_t height, int64_t width);

  // [h, w] int64 ids 0..n-1 of (scan_id, camera): from memory, else from the folder, else
  // compute() (then stored). Safe to call from several threads; two threads missing the same key
  // at once may both compute it (the result is the same: SLIC is deterministic).
  at::Tensor get(const std::string& scan_id, const std::string& camera, const std::function<at::Tensor()>& compute);

  int64_t hits() const;
  int64_t misses() const;     // compute() calls
  int64_t disk_hits() const;
  size_t size() const;

  // The file a key is stored in (folder mode).
  std::string file_for(const std::string& scan_id, const std::string& camera) const;

 private:
  std::string folder_;
  std::string tag_;
  int64_t height_, width_;
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, std::string>, at::Tensor> memory_;  // int16 [h, w]
  int64_t hits_ = 0, misses_ = 0, disk_hits_ = 0;
};

}  // namespace limoe::stages

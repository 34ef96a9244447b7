// SuperpixelCache: int16 in memory (4x smaller than the int64 ids), 16-bit PNG on disk.
#include "stages/common/superpixel_cache.h"

#include <ATen/ATen.h>

#include <cctype>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace limoe::stages {
namespace fs = std::filesystem;

namespace {

std::string sanitize(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) out.push_back((std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.') ? c : '_');
  return out;
}

at::Tensor to_int16(const at::Tensor& ids, int64_t h, int64_t w, const std::string& who) {
  if (ids.dim() != 2 || ids.size(0) != h || ids.size(1) != w)
    throw std::runtime_error(who + ": superpixels must be [" + std::to_string(h) + ", " + std::to_string(w) + "], got " +
                             std::string(c10::str(ids.sizes())));
  if (ids.numel() > 0 && (ids.min().item<int64_t>() < 0 || ids.max().item<int64_t>() > 32767))
    throw std::runtime_error(who + ": superpixel ids must lie in [0, 32767]");
  return ids.to(at::kShort).contiguous();
}

}  // namespace

SuperpixelCache::SuperpixelCache(std::string folder, geometry::SuperpixelOptions o, int64_t height, int64_t width)
    : folder_(std::move(folder)), height_(height), width_(width) {
  std::ostringstream tag;
  if (!o.precomputed_dir.empty())
    tag << "precomputed_" << height << "x" << width;  // one source of segments per cache folder
  else if (o.full_resolution)
    tag << "slicfull" << o.num_segments << "_c" << o.compactness << "_s" << o.blur_sigma << "_i" << o.iterations << "_"
        << height << "x" << width;
  else
    tag << "slic" << o.num_segments << "_r" << o.ruler << "_s" << o.blur_sigma << "_i" << o.iterations << "_m"
        << o.min_element_percent << "_" << height << "x" << width;
  tag_ = sanitize(tag.str());
  if (!folder_.empty()) fs::create_directories(folder_);
}

std::string SuperpixelCache::file_for(const std::string& scan_id, const std::string& camera) const {
  return (fs::path(folder_) / tag_ / (sanitize(scan_id) + "__" + sanitize(camera) + ".png")).string();
}

at::Tensor SuperpixelCache::get(const std::string& scan_id, const std::string& camera,
                                const std::function<at::Tensor()>& compute) {
  const auto key = std::make_pair(scan_id, camera);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = memory_.find(key);
    if (it != memory_.end()) {
      ++hits_;
      return it->second.to(at::kLong);
    }
  }
  at::Tensor stored;
  if (!folder_.empty()) {
    const std::string path = file_for(scan_id, camera);
    if (fs::exists(path)) {
      cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
      if (m.empty() || m.type() != CV_16UC1 || m.rows != height_ || m.cols != width_)
        throw std::runtime_error(path + ": not a " + std::to_string(width_) + "x" + std::to_string(height_) +
                                 " 16-bit superpixel PNG (delete it to recompute)");
      stored = at::from_blob(m.data, {height_, width_}, at::kShort).clone();
      std::lock_guard<std::mutex> lock(mutex_);
      ++disk_hits_;
    }
  }
  if (!stored.defined()) {
    stored = to_int16(compute(), height_, width_, scan_id + " " + camera);
    if (!folder_.empty()) {
      const std::string path = file_for(scan_id, camera);
      fs::create_directories(fs::path(path).parent_path());
      cv::Mat m(static_cast<int>(height_), static_cast<int>(width_), CV_16UC1, stored.data_ptr());
      // Unique temporary name per thread and key, then rename: readers never see a partial file.
      std::ostringstream tmp;
      tmp << path << ".tmp" << std::hash<std::thread::id>{}(std::this_thread::get_id()) << ".png";
      if (!cv::imwrite(tmp.str(), m)) throw std::runtime_error(tmp.str() + ": cannot write the superpixel PNG");
      fs::rename(tmp.str(), path);
    }
    std::lock_guard<std::mutex> lock(mutex_);
    ++misses_;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  memory_.emplace(key, stored);
  return stored.to(at::kLong);
}

int64_t SuperpixelCache::hits() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return hits_;
}
int64_t SuperpixelCache::misses() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return misses_;
}
int64_t SuperpixelCache::disk_hits() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return disk_hits_;
}
size_t SuperpixelCache::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return memory_.size();
}

}  // namespace limoe::stages

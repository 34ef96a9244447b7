// Preview pictures with OpenCV drawing; colours are the display colours of classes.cc.
#include "limoe/data/synthetic/preview.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "limoe/data/synthetic/classes.h"

namespace limoe::data::synthetic {
namespace {

cv::Scalar bgr_of(int raw) {
  const auto& c = raw_class_info(raw).rgb;
  return cv::Scalar(c[2], c[1], c[0]);
}

std::vector<uint8_t> encode(const cv::Mat& m) {
  std::vector<uint8_t> out;
  if (!cv::imencode(".png", m, out)) throw std::runtime_error("preview PNG encoding failed");
  return out;
}

}  // namespace

std::vector<uint8_t> render_bev_png(const SyntheticFrame& f, const SyntheticOptions& o, double half_extent, int size) {
  cv::Mat img(size, size, CV_8UC3, cv::Scalar(18, 18, 18));
  const double scale = size / (2 * half_extent);
  // Grid rings every 10 m around the sensor.
  for (double r = 10; r <= half_extent * 1.5; r += 10)
    cv::circle(img, {size / 2, size / 2}, static_cast<int>(r * scale), cv::Scalar(45, 45, 45), 1, cv::LINE_AA);
  const bool nusc = o.convention == "nuscenes";
  std::vector<int64_t> counts(kNumRawClasses, 0);
  for (int64_t i = 0; i < f.num_points(); ++i) {
    const float* p = &f.points[static_cast<size_t>(i) * 4];
    const double fwd = nusc ? p[1] : p[0], left = nusc ? -p[0] : p[1];
    const int u = static_cast<int>(size / 2 - left * scale), v = static_cast<int>(size / 2 - fwd * scale);
    if (u < 0 || v < 0 || u >= size || v >= size) continue;
    const int raw = f.raw_labels[static_cast<size_t>(i)];
    ++counts[static_cast<size_t>(raw)];
    cv::rectangle(img, {u, v}, {u + 1, v + 1}, bgr_of(raw), cv::FILLED);
  }
  cv::drawMarker(img, {size / 2, size / 2}, cv::Scalar(255, 255, 255), cv::MARKER_TRIANGLE_UP, 14, 2);
  int y = 22;
  for (int raw = 1; raw < kNumRawClasses; ++raw) {
    if (counts[static_cast<size_t>(raw)] == 0) continue;
    cv::rectangle(img, {10, y - 11}, {24, y + 1}, bgr_of(raw), cv::FILLED);
    cv::putText(img, raw_class_info(raw).name, {30, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(230, 230, 230), 1,
                cv::LINE_AA);
    y += 18;
  }
  cv::putText(img, o.preset + "  " + std::to_string(f.num_points()) + " points  (10 m rings)", {10, size - 12},
              cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
  return encode(img);
}

std::vector<uint8_t> render_camera_preview_png(const SyntheticFrame& f, int camera) {
  if (camera < 0 || camera >= static_cast<int>(f.cameras.size()))
    throw std::out_of_range("render_camera_preview_png: the frame has no camera " + std::to_string(camera));
  const SyntheticCameraFrame& c = f.cameras[static_cast<size_t>(camera)];
  const int W = c.width, H = c.height;
  cv::Mat out(2 * H, W, CV_8UC3);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const size_t px = static_cast<size_t>(v) * W + u;
      out.at<cv::Vec3b>(v, u) = cv::Vec3b(c.rgb[px * 3 + 2], c.rgb[px * 3 + 1], c.rgb[px * 3]);
      const cv::Scalar m = c.mask[px] == kUnlabeled ? cv::Scalar(40, 40, 40) : bgr_of(c.mask[px]);
      out.at<cv::Vec3b>(H + v, u) = cv::Vec3b(static_cast<uint8_t>(m[0] * 0.6), static_cast<uint8_t>(m[1] * 0.6),
                                              static_cast<uint8_t>(m[2] * 0.6));
    }
  const auto& t = c.lidar_to_cam;
  const auto& k = c.intrinsics;
  for (int64_t i = 0; i < f.num_points(); ++i) {
    const float* p = &f.points[static_cast<size_t>(i) * 4];
    const double x = t[0] * p[0] + t[1] * p[1] + t[2] * p[2] + t[3];
    const double y = t[4] * p[0] + t[5] * p[1] + t[6] * p[2] + t[7];
    const double z = t[8] * p[0] + t[9] * p[1] + t[10] * p[2] + t[11];
    if (z <= 1.0) continue;
    const double u = k[0] * x / z + k[2], v = k[4] * y / z + k[5];
    if (u < 0 || v < 0 || u >= W || v >= H) continue;
    const cv::Scalar col = bgr_of(f.raw_labels[static_cast<size_t>(i)]);
    out.at<cv::Vec3b>(H + static_cast<int>(v), static_cast<int>(u)) =
        cv::Vec3b(static_cast<uint8_t>(col[0]), static_cast<uint8_t>(col[1]), static_cast<uint8_t>(col[2]));
  }
  return encode(out);
}

}  // namespace limoe::data::synthetic

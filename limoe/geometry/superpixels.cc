// slic_superpixels(): Lab conversion, blur, SLIC, connectivity, then renumbering in raster order
// so that ids do not depend on OpenCV's internal seed order.
#include "limoe/geometry/superpixels.h"

#include <ATen/ATen.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>
#include <stdexcept>
#include <vector>

namespace limoe::geometry {

at::Tensor slic_superpixels(const at::Tensor& image, const SuperpixelOptions& o) {
  if (image.dim() != 3 || image.size(2) != 3 || image.scalar_type() != at::kByte)
    throw std::invalid_argument("slic_superpixels: image must be [H, W, 3] uint8, got " +
                                std::string(c10::str(image.sizes())) + " " + std::string(c10::toString(image.scalar_type())));
  if (o.num_segments <= 0) throw std::invalid_argument("slic_superpixels: num_segments must be > 0");
  const int H = static_cast<int>(image.size(0)), W = static_cast<int>(image.size(1));
  if (H == 0 || W == 0) return at::zeros({H, W}, at::kLong);
  at::Tensor img = image.contiguous();
  cv::Mat rgb(H, W, CV_8UC3, img.data_ptr<uint8_t>());
  cv::Mat lab;
  cv::cvtColor(rgb, lab, cv::COLOR_RGB2Lab);
  if (o.blur_sigma > 0) cv::GaussianBlur(lab, lab, cv::Size(0, 0), o.blur_sigma);
  const int region = std::max(2, static_cast<int>(std::lround(std::sqrt(static_cast<double>(H) * W / o.num_segments))));
  auto slic = cv::ximgproc::createSuperpixelSLIC(lab, cv::ximgproc::SLIC, region, static_cast<float>(o.ruler));
  slic->iterate(o.iterations);
  if (o.min_element_percent > 0) slic->enforceLabelConnectivity(o.min_element_percent);
  cv::Mat labels;
  slic->getLabels(labels);

  at::Tensor out = at::empty({H, W}, at::kLong);
  int64_t* dst = out.data_ptr<int64_t>();
  std::vector<int64_t> remap(static_cast<size_t>(slic->getNumberOfSuperpixels()) + 1, -1);
  int64_t next = 0;
  for (int r = 0; r < H; ++r) {
    const int* row = labels.ptr<int>(r);
    for (int c = 0; c < W; ++c) {
      const int l = row[c];
      if (l < 0) throw std::runtime_error("slic_superpixels: OpenCV returned a negative label");
      if (static_cast<size_t>(l) >= remap.size()) remap.resize(static_cast<size_t>(l) + 1, -1);
      if (remap[l] < 0) remap[l] = next++;
      dst[static_cast<int64_t>(r) * W + c] = remap[l];
    }
  }
  return out;
}

}  // namespace limoe::geometry

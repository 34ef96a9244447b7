// make_camera_view(): project, resize, segment, rescale pairs.
#include "limoe/geometry/image_pairing.h"

#include <ATen/ATen.h>

#include <stdexcept>

#include "limoe/geometry/camera_projection.h"

namespace limoe::geometry {

CameraView make_camera_view(const data::Scan& scan, const data::Camera& camera, const PairingOptions& o) {
  if (!camera.image.defined())
    throw std::runtime_error(scan.source + ": camera " + camera.name + " has no image loaded (stage 1 needs images)");
  if (camera.image.dim() != 3 || camera.image.size(2) != 3 || camera.image.scalar_type() != at::kByte)
    throw std::runtime_error(scan.source + ": camera " + camera.name + " image must be [H, W, 3] uint8");
  const int64_t H = camera.image.size(0), W = camera.image.size(1);
  CameraView view;
  // Resize: bilinear for the image (align_corners false, as cv2/PIL resize), nearest for masks.
  at::Tensor chw = camera.image.permute({2, 0, 1}).unsqueeze(0).to(at::kFloat);
  at::Tensor resized = at::upsample_bilinear2d(chw, {o.height, o.width}, false);
  if (o.compute_superpixels) {
    at::Tensor rgb8 = resized.round().clamp(0, 255).to(at::kByte).squeeze(0).permute({1, 2, 0}).contiguous();
    view.superpixels = slic_superpixels(rgb8, o.superpixels);
    view.num_superpixels = view.superpixels.numel() ? view.superpixels.max().item<int64_t>() + 1 : 0;
  }
  at::Tensor mean = at::tensor({o.mean[0], o.mean[1], o.mean[2]}).view({3, 1, 1});
  at::Tensor stddev = at::tensor({o.stddev[0], o.stddev[1], o.stddev[2]}).view({3, 1, 1});
  view.image = ((resized.squeeze(0) / 255.0f) - mean) / stddev;
  if (camera.class_mask.defined()) {
    at::Tensor m = camera.class_mask.to(at::kFloat).unsqueeze(0).unsqueeze(0);
    view.class_mask = at::upsample_nearest2d(m, {o.height, o.width}).squeeze(0).squeeze(0).to(at::kLong);
  }

  data::Camera sized = camera;
  sized.width = W;
  sized.height = H;
  set_view_pairs(view, scan.points, sized, o);
  return view;
}

void set_view_pairs(CameraView& view, const at::Tensor& points, const data::Camera& camera, const PairingOptions& o) {
  if (camera.width < 1 || camera.height < 1)
    throw std::runtime_error("camera " + camera.name + ": image size unknown, cannot pair points");
  PixelPairs pairs = project_to_camera(points, camera, o.min_depth, 1.0);
  view.point_index = pairs.point_index;
  const double sy = static_cast<double>(o.height) / static_cast<double>(camera.height);
  const double sx = static_cast<double>(o.width) / static_cast<double>(camera.width);
  // Pixel centres: continuous coordinate u maps to u * sx at the new size; round down to the cell.
  view.rows = at::floor(pairs.v * sy).clamp(0, static_cast<double>(o.height - 1)).to(at::kLong);
  view.cols = at::floor(pairs.u * sx).clamp(0, static_cast<double>(o.width - 1)).to(at::kLong);
}

CameraView flip_horizontal(const CameraView& v) {
  CameraView f = v;
  f.image = v.image.flip({2});
  if (v.superpixels.defined()) f.superpixels = v.superpixels.flip({1});
  if (v.class_mask.defined()) f.class_mask = v.class_mask.flip({1});
  const int64_t w = v.image.size(2);
  f.cols = (w - 1) - v.cols;
  return f;
}

}  // namespace limoe::geometry

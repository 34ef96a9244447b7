// make_camera_view(): project, resize, segment, rescale pairs.
#include "limoe/geometry/image_pairing.h"

#include <ATen/ATen.h>

#include <filesystem>
#include <stdexcept>

#include "limoe/data/image_io.h"
#include "limoe/geometry/camera_projection.h"
#include "limoe/geometry/slic_full_resolution.h"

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
  if (o.compute_superpixels && !o.superpixels.precomputed_dir.empty()) {
    if (camera.token.empty())
      throw std::runtime_error(scan.source + ": camera " + camera.name +
                               " has no sample_data token; precomputed superpixels are named by it (nuScenes only)");
    const std::string path = (std::filesystem::path(o.superpixels.precomputed_dir) / (camera.token + ".png")).string();
    const at::Tensor ids = data::read_mask_png(path);
    if (ids.size(0) != H || ids.size(1) != W)
      throw std::runtime_error(path + ": superpixels are " + std::to_string(ids.size(1)) + "x" + std::to_string(ids.size(0)) +
                               ", the camera image " + std::to_string(W) + "x" + std::to_string(H));
    view.superpixels = resize_segments_nearest(ids, o.height, o.width);
  } else if (o.compute_superpixels && o.superpixels.full_resolution) {
    FullResolutionSlicOptions f;
    f.num_segments = o.superpixels.num_segments;
    f.compactness = o.superpixels.compactness;
    f.sigma = o.superpixels.blur_sigma;
    f.iterations = o.superpixels.iterations;
    view.superpixels = resize_segments_nearest(slic_full_resolution(camera.image, f), o.height, o.width);
  } else if (o.compute_superpixels) {
    at::Tensor rgb8 = resized.round().clamp(0, 255).to(at::kByte).squeeze(0).permute({1, 2, 0}).contiguous();
    view.superpixels = slic_superpixels(rgb8, o.superpixels);
  }
  if (o.compute_superpixels)
    view.num_superpixels = view.superpixels.numel() ? view.superpixels.max().item<int64_t>() + 1 : 0;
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
  const int64_t H = camera.height, W = camera.width;
  const double sy = static_cast<double>(o.height) / static_cast<double>(H);
  const double sx = static_cast<double>(o.width) / static_cast<double>(W);
  if (o.upstream_pixels) {
    // LiMoE / SLidR: 0 < u < W - 1 and 0 < v < H - 1, the full-size pixel round(u), rescaled and
    // rounded again (at::round, like np.round, rounds halves to even), clamped to size - 1.
    PixelPairs pairs = project_to_camera(points, camera, o.min_depth, 0.0);
    const at::Tensor keep = pairs.u.lt(static_cast<double>(W - 1)) & pairs.v.lt(static_cast<double>(H - 1));
    const at::Tensor rows = keep.nonzero().select(1, 0);
    view.point_index = pairs.point_index.index_select(0, rows);
    const at::Tensor u = at::round(pairs.u.index_select(0, rows)), v = at::round(pairs.v.index_select(0, rows));
    view.rows = at::round(v * sy).clamp(0, static_cast<double>(o.height - 1)).to(at::kLong);
    view.cols = at::round(u * sx).clamp(0, static_cast<double>(o.width - 1)).to(at::kLong);
  } else {
    PixelPairs pairs = project_to_camera(points, camera, o.min_depth, 1.0);
    view.point_index = pairs.point_index;
    // Continuous coordinate u maps to u * sx at the new size; round down to the cell.
    view.rows = at::floor(pairs.v * sy).clamp(0, static_cast<double>(o.height - 1)).to(at::kLong);
    view.cols = at::floor(pairs.u * sx).clamp(0, static_cast<double>(o.width - 1)).to(at::kLong);
  }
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

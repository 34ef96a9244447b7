// project_to_camera(): one 4x4 and one 3x3 product per point in double precision.
#include "limoe/geometry/camera_projection.h"

#include <ATen/ATen.h>

#include <stdexcept>

namespace limoe::geometry {

PixelPairs project_to_camera(const at::Tensor& points, const data::Camera& camera, double min_depth,
                             double margin) {
  if (points.dim() != 2 || points.size(1) < 3)
    throw std::invalid_argument("project_to_camera: points must be [N, >=3], got " +
                                std::string(c10::str(points.sizes())));
  if (camera.width <= 0 || camera.height <= 0)
    throw std::invalid_argument("project_to_camera: camera '" + camera.name + "' has no image size");
  const at::Tensor xyz = points.slice(1, 0, 3).to(at::kDouble).contiguous();
  const at::Tensor T = at::from_blob(const_cast<double*>(camera.lidar_to_cam.data()), {4, 4}, at::kDouble);
  const at::Tensor K = at::from_blob(const_cast<double*>(camera.intrinsics.data()), {3, 3}, at::kDouble);
  const at::Tensor cam = at::matmul(xyz, T.slice(0, 0, 3).slice(1, 0, 3).t()) + T.slice(0, 0, 3).select(1, 3);
  const at::Tensor img = at::matmul(cam, K.t());
  const at::Tensor depth = cam.select(1, 2);
  const at::Tensor w = img.select(1, 2);
  const at::Tensor u = img.select(1, 0) / w;
  const at::Tensor v = img.select(1, 1) / w;
  const double W = static_cast<double>(camera.width), H = static_cast<double>(camera.height);
  const at::Tensor keep = depth.gt(min_depth) & u.gt(margin) & u.lt(W - margin) & v.gt(margin) & v.lt(H - margin);
  PixelPairs out;
  out.point_index = keep.nonzero().select(1, 0);
  out.u = u.index_select(0, out.point_index);
  out.v = v.index_select(0, out.point_index);
  out.depth = depth.index_select(0, out.point_index);
  return out;
}

}  // namespace limoe::geometry

// Ring recovery from azimuth wrap-around.
#include "limoe/data/ring_recovery.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace limoe::data {

at::Tensor recover_rings(const at::Tensor& points, int64_t num_rings) {
  if (!points.defined() || points.dim() != 2 || points.size(1) < 2)
    throw std::invalid_argument("recover_rings: points must be [N, >=2]");
  if (num_rings < 1) throw std::invalid_argument("recover_rings: num_rings must be >= 1");
  const at::Tensor p = points.to(at::kFloat).contiguous();
  const int64_t n = p.size(0), stride = p.size(1);
  const float* src = p.data_ptr<float>();
  at::Tensor ring = at::empty({n}, at::kLong);
  int64_t* dst = ring.data_ptr<int64_t>();
  int64_t current = 0;
  double prev_u = 0.0;
  for (int64_t i = 0; i < n; ++i) {
    const double x = src[i * stride], y = src[i * stride + 1];
    const double u = 0.5 * (-std::atan2(y, -x) / M_PI + 1.0);
    if (i > 0 && prev_u > 0.8 && u < 0.2) ++current;
    dst[i] = std::min(current, num_rings - 1);
    prev_u = u;
  }
  return ring;
}

}  // namespace limoe::data

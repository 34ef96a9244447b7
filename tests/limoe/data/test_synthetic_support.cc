// The slow projection loop of test_synthetic_support.h, written straight from the pinhole model.
#include "tests/limoe/data/test_synthetic_support.h"

#include <ATen/ATen.h>

#include <cmath>

namespace limoe::test {

MaskAgreement mask_agreement(const at::Tensor& points, const at::Tensor& labels, const data::Camera& camera,
                             const std::array<double, 16>& m) {
  MaskAgreement a;
  const at::Tensor p = points.contiguous();
  const at::Tensor l = labels.contiguous();
  const at::Tensor mask = camera.class_mask.contiguous();
  const float* pp = p.data_ptr<float>();
  const int64_t* ll = l.data_ptr<int64_t>();
  const int64_t* mm = mask.data_ptr<int64_t>();
  const int64_t H = mask.size(0), W = mask.size(1);
  const auto& k = camera.intrinsics;
  for (int64_t i = 0; i < p.size(0); ++i) {
    const double x = pp[i * 4], y = pp[i * 4 + 1], z = pp[i * 4 + 2];
    const double cx = m[0] * x + m[1] * y + m[2] * z + m[3];
    const double cy = m[4] * x + m[5] * y + m[6] * z + m[7];
    const double cz = m[8] * x + m[9] * y + m[10] * z + m[11];
    if (cz <= 1.0) continue;
    const double u = (k[0] * cx + k[1] * cy + k[2] * cz) / cz;
    const double v = (k[3] * cx + k[4] * cy + k[5] * cz) / cz;
    if (u < 0 || v < 0 || u >= W || v >= H) continue;
    const int64_t iu = static_cast<int64_t>(std::floor(u)), iv = static_cast<int64_t>(std::floor(v));
    ++a.projected;
    if (mm[iv * W + iu] == ll[i]) ++a.agree;
  }
  return a;
}

}  // namespace limoe::test

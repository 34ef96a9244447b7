// 4x4 row-major rigid transforms and [w, x, y, z] Hamilton quaternions for calibration chains.
// Not for: per-point tensor transforms (camera_projection.h) or augmentation matrices.
#pragma once

#include <array>

namespace limoe::data {

using Mat3 = std::array<double, 9>;   // row-major 3x3
using Mat4 = std::array<double, 16>;  // row-major 4x4
using Vec3 = std::array<double, 3>;
using Quat = std::array<double, 4>;   // w, x, y, z (Hamilton, as pyquaternion / nuScenes)

// Rotation of the normalised quaternion. Throws std::invalid_argument for a (near) zero norm.
Mat3 quaternion_to_rotation(const Quat& wxyz);

// [R(q) t; 0 0 0 1]: maps points of the child frame into the parent frame (p' = R p + t).
Mat4 rigid_from_pose(const Vec3& translation, const Quat& wxyz);

Mat4 mat4_mul(const Mat4& a, const Mat4& b);
// Inverse of a rigid transform [R t] -> [R^T, -R^T t] (exact, no general inversion).
Mat4 rigid_inverse(const Mat4& m);
Vec3 mat4_apply(const Mat4& m, const Vec3& p);

}  // namespace limoe::data

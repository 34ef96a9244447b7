// Physical and geometric constants the corruption models share (docs/robustness.md).
#pragma once

namespace limoe::corrupt {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;
inline constexpr double kSpeedOfLight = 299792458.0;  // m/s

}  // namespace limoe::corrupt

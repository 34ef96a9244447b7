// Point Cloud Library .pcd files (v0.7 header; DATA ascii or binary): fields x y z, an optional
// intensity (intensity / reflectance / remission) and ring, any order; other fields skipped.
// Not for: DATA binary_compressed (refused with a message), organised-cloud NaN points (an error).
#pragma once

#include <string>

#include "limoe/data/point_columns.h"

namespace limoe::data {

// Throws naming the file for: a bad or incomplete header, unknown SIZE/TYPE pairs, x/y/z missing,
// POINTS != WIDTH * HEIGHT, fewer data than POINTS says (truncated), a value that does not parse
// (ASCII), NaN / Inf values, DATA binary_compressed.
PointColumns read_pcd_file(const std::string& path);

}  // namespace limoe::data

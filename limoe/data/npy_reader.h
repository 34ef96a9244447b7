// NumPy .npy arrays of points: float32 or float64 (either byte order), shape [N, 3 | 4 | 5]
// = x y z [intensity [ring]], C or Fortran order.
// Not for: .npz archives, structured dtypes or other shapes (refused with a message).
#pragma once

#include <string>

#include "limoe/data/point_columns.h"

namespace limoe::data {

// Throws naming the file for: a missing magic, an unknown format version, a header that is not a
// dict with descr / fortran_order / shape, a dtype other than f4 / f8, a shape other than
// [N, 3..5], fewer or more data bytes than the shape says, NaN / Inf values, a non-integer ring.
PointColumns read_npy_file(const std::string& path);

}  // namespace limoe::data

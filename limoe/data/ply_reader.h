// Stanford .ply point clouds (format ascii, binary_little_endian, binary_big_endian): the vertex
// element's x y z, an optional intensity (intensity / reflectance / remission / scalar_intensity)
// and ring; other vertex properties skipped; elements after the vertices (faces) ignored.
// Not for: meshes (faces are not read) or list properties on vertices (refused).
#pragma once

#include <string>

#include "limoe/data/point_columns.h"

namespace limoe::data {

// Throws naming the file for: a missing "ply" magic or end_header, an unknown format or property
// type, no vertex element, x/y/z missing, an element before the vertices that has list
// properties, fewer data than the vertex count says (truncated), unparsable ASCII values,
// NaN / Inf values.
PointColumns read_ply_file(const std::string& path);

}  // namespace limoe::data

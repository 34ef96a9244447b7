// What the single-scan readers (.pcd, .ply, .npy) promise about the columns they return, checked
// on every input a reader accepts: xyz [N, 3] float32, intensity and ring [N] when present,
// every value finite, |x|, |y|, |z| within kMaxPointCoordinate (as the .bin reader), rings
// non-negative. A violation is a silent accept of a bad file: it aborts, so libFuzzer keeps it.
#pragma once

#include <ATen/ATen.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "fuzz_support.h"

#include "limoe/data/point_columns.h"
#include "limoe/data/point_file.h"

namespace limoe::fuzz {

inline void fail_point_contract(const std::string& path, const char* what) {
  std::fprintf(stderr, "fuzz: %s accepted with %s\n", path.c_str(), what);
  std::abort();
}

inline void check_point_columns(const data::PointColumns& c, const std::string& path) {
  if (!c.xyz.defined() || c.xyz.dim() != 2 || c.xyz.size(1) != 3 || c.xyz.scalar_type() != at::kFloat)
    fail_point_contract(path, "xyz not [N, 3] float32");
  const int64_t n = c.xyz.size(0);
  if (!at::isfinite(c.xyz).all().item<bool>()) fail_point_contract(path, "a non-finite coordinate");
  if (n > 0 && c.xyz.abs().max().item<double>() > data::kMaxPointCoordinate)
    fail_point_contract(path, "a coordinate beyond kMaxPointCoordinate");
  if (c.intensity.defined()) {
    if (c.intensity.dim() != 1 || c.intensity.size(0) != n) fail_point_contract(path, "intensity not [N]");
    if (!at::isfinite(c.intensity).all().item<bool>()) fail_point_contract(path, "a non-finite intensity");
  }
  if (c.ring.defined()) {
    if (c.ring.dim() != 1 || c.ring.size(0) != n || c.ring.scalar_type() != at::kLong)
      fail_point_contract(path, "ring not [N] int64");
    if (n > 0 && c.ring.min().item<int64_t>() < 0) fail_point_contract(path, "a negative ring");
  }
}

// One execution of a single-scan reader target: the input as <scratch>/<file_name>, read, and
// either refused naming the file or accepted meeting the contract above.
inline int fuzz_point_reader(const uint8_t* data, size_t size, const std::string& file_name,
                             data::PointColumns (*read)(const std::string&)) {
  const std::string path = write_scratch_file(file_name, data, size);
  try {
    check_point_columns(read(path), path);
  } catch (const std::runtime_error& e) {
    require_names_source(e, path);
  }
  return 0;
}

}  // namespace limoe::fuzz

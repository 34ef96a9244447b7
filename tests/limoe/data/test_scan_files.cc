// Single-scan readers (.pcd ascii/binary, .ply ascii/binary little/big endian, .npy): hand-made
// files of every variant (the .npy ones written by numpy), and bad files (truncated, NaN, header
// lies, unsupported variants) whose errors name the file.
#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "limoe/data/scan_file.h"
#include "tests/limoe/data/reader_test_support.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using Catch::Contains;
namespace fs = std::filesystem;

namespace {

// The three points every file below holds: x, y, z, intensity, ring.
const double kPts[3][5] = {{1.5, -2.0, 0.25, 10, 3}, {0.0, 4.75, -1.0, 0, 0}, {-3.125, 0.0, 2.0, 255, 31}};

template <typename T>
void put(std::string* s, T v, bool big_endian = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  s->append(b, sizeof(T));
}

std::string write_file(const fs::path& dir, const std::string& name, const std::string& bytes) {
  const fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p.string();
}

void check_points(const limoe::data::Scan& s, bool with_intensity, bool with_ring) {
  REQUIRE(s.num_points() == 3);
  for (int i = 0; i < 3; ++i) {
    INFO("point " << i);
    for (int k = 0; k < 3; ++k) CHECK(s.points[i][k].item<float>() == static_cast<float>(kPts[i][k]));
    CHECK(s.points[i][3].item<float>() == (with_intensity ? static_cast<float>(kPts[i][3]) : limoe::data::kMissingIntensity));
    if (with_ring) CHECK(s.ring[i].item<int64_t>() == static_cast<int64_t>(kPts[i][4]));
  }
  CHECK(s.has_ring() == with_ring);
}

std::string pcd_header(const std::string& fields, const std::string& size, const std::string& type,
                       const std::string& count, int points, const std::string& data) {
  return "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " + size + "\nTYPE " +
         type + "\nCOUNT " + count + "\nWIDTH " + std::to_string(points) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
         std::to_string(points) + "\nDATA " + data + "\n";
}

}  // namespace

TEST_CASE("pcd ascii: any field order, other fields skipped, xyz-only gets the fill intensity", "[data][scan_file]") {
  const fs::path dir = limoe::test::scratch_dir("pcd_ascii");
  std::string t = pcd_header("intensity x rgb z y ring", "4 4 4 4 4 2", "F F U F F U", "1 1 1 1 1 1", 3, "ascii");
  for (const auto& p : kPts)
    t += std::to_string(p[3]) + " " + std::to_string(p[0]) + " 4278190335 " + std::to_string(p[2]) + " " +
         std::to_string(p[1]) + " " + std::to_string(static_cast<int>(p[4])) + "\n";
  const auto s = limoe::data::read_scan_file(write_file(dir, "a.pcd", t));
  check_points(s, true, true);
  CHECK(s.id == "a");
  std::string xyz = pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 3, "ascii");
  for (const auto& p : kPts) xyz += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\r\n";
  check_points(limoe::data::read_scan_file(write_file(dir, "xyz.pcd", xyz)), false, false);
}

TEST_CASE("pcd binary: mixed types and multi-count fields", "[data][scan_file]") {
  const fs::path dir = limoe::test::scratch_dir("pcd_binary");
  std::string b = pcd_header("y x z normal intensity ring", "8 4 4 4 1 2", "F F F F U U", "1 1 1 3 1 1", 3, "binary");
  for (const auto& p : kPts) {
    put<double>(&b, p[1]);
    put<float>(&b, static_cast<float>(p[0]));
    put<float>(&b, static_cast<float>(p[2]));
    for (int k = 0; k < 3; ++k) put<float>(&b, 9.0f);
    put<uint8_t>(&b, static_cast<uint8_t>(p[3]));
    put<uint16_t>(&b, static_cast<uint16_t>(p[4]));
  }
  check_points(limoe::data::read_scan_file(write_file(dir, "b.pcd", b)), true, true);
  // Header lie: 4 points announced, 3 stored.
  std::string lie = b;
  lie.replace(lie.find("WIDTH 3"), 7, "WIDTH 4").replace(lie.find("POINTS 3"), 8, "POINTS 4");
  const std::string lie_path = write_file(dir, "lie.pcd", lie);
  CHECK_THROWS_WITH(limoe::data::read_scan_file(lie_path), Contains(lie_path) && Contains("truncated") && Contains("4 points"));
  std::string compressed = pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 3, "binary_compressed");
  const std::string cpath = write_file(dir, "c.pcd", compressed + std::string(16, '\0'));
  CHECK_THROWS_WITH(limoe::data::read_scan_file(cpath), Contains(cpath) && Contains("binary_compressed"));
}

TEST_CASE("pcd errors: NaN, missing z, short rows, inconsistent header", "[data][scan_file]") {
  const fs::path dir = limoe::test::scratch_dir("pcd_bad");
  const std::string nan_path =
      write_file(dir, "nan.pcd", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 2, "ascii") + "1 2 3\nnan 0 0\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(nan_path), Contains(nan_path) && Contains("point 1") && Contains("NaN"));
  const std::string noz = write_file(dir, "noz.pcd", pcd_header("x y", "4 4", "F F", "1 1", 1, "ascii") + "1 2\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(noz), Contains(noz) && Contains("x, y and z"));
  const std::string rows = write_file(dir, "rows.pcd", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 3, "ascii") + "1 2 3\n4 5\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(rows), Contains(rows) && Contains("row 1 has only 2 values"));
  const std::string more = write_file(dir, "more.pcd", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 2, "ascii") + "1 2 3 4\n5 6 7\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(more), Contains(more) && Contains("row 0 has more than the 3 values"));
  const std::string few = write_file(dir, "few.pcd", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 3, "ascii") + "1 2 3\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(few), Contains(few) && Contains("after 1 rows"));
  std::string bad = pcd_header("x y z", "4 4", "F F F", "1 1 1", 1, "ascii") + "1 2 3\n";
  const std::string bad_path = write_file(dir, "bad.pcd", bad);
  CHECK_THROWS_WITH(limoe::data::read_scan_file(bad_path), Contains(bad_path) && Contains("SIZE"));
  const std::string word = write_file(dir, "word.pcd", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 1, "ascii") + "1 two 3\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(word), Contains(word) && Contains("'two'"));
}

TEST_CASE("ply ascii and binary little / big endian, faces after the vertices ignored", "[data][scan_file]") {
  const fs::path dir = limoe::test::scratch_dir("ply");
  std::string a = "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 3\nproperty float x\nproperty float y\n"
                  "property float z\nproperty uchar red\nproperty float intensity\nproperty int ring\n"
                  "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& p : kPts)
    a += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + " 200 " + std::to_string(p[3]) +
         " " + std::to_string(static_cast<int>(p[4])) + "\n";
  a += "3 0 1 2\n";
  check_points(limoe::data::read_scan_file(write_file(dir, "a.ply", a)), true, true);
  for (bool big : {false, true}) {
    std::string b = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
                    "property float reflectance\nproperty ushort ring\nelement face 1\n"
                    "property list uchar int vertex_indices\nend_header\n";
    for (const auto& p : kPts) {
      for (int k = 0; k < 3; ++k) put<double>(&b, p[k], big);
      put<float>(&b, static_cast<float>(p[3]), big);
      put<uint16_t>(&b, static_cast<uint16_t>(p[4]), big);
    }
    put<uint8_t>(&b, 3);
    for (int k = 0; k < 3; ++k) put<int32_t>(&b, k, big);
    INFO("big endian " << big);
    check_points(limoe::data::read_scan_file(write_file(dir, big ? "be.ply" : "le.ply", b)), true, true);
  }
  std::string xyz = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    "property float z\nend_header\n";
  for (const auto& p : kPts)
    for (int k = 0; k < 3; ++k) put<float>(&xyz, static_cast<float>(p[k]));
  check_points(limoe::data::read_scan_file(write_file(dir, "xyz.ply", xyz)), false, false);
}

TEST_CASE("ply errors: truncated, NaN, no vertices, missing magic", "[data][scan_file]") {
  const fs::path dir = limoe::test::scratch_dir("ply_bad");
  std::string b = "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                  "property float z\nend_header\n";
  for (int i = 0; i < 9; ++i) put<float>(&b, 1.0f);
  const std::string trunc = write_file(dir, "t.ply", b);
  CHECK_THROWS_WITH(limoe::data::read_scan_file(trunc), Contains(trunc) && Contains("truncated") && Contains("4 vertices"));
  for (int i = 0; i < 2; ++i) put<float>(&b, 1.0f);
  put<float>(&b, std::nanf(""));
  const std::string nan = write_file(dir, "n.ply", b);
  CHECK_THROWS_WITH(limoe::data::read_scan_file(nan), Contains(nan) && Contains("point 3") && Contains("NaN"));
  const std::string nov = write_file(dir, "nov.ply", "ply\nformat ascii 1.0\nelement face 0\nend_header\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(nov), Contains(nov) && Contains("no vertex element"));
  const std::string magic = write_file(dir, "m.ply", "PLY?\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(magic), Contains(magic) && Contains("not a PLY file"));
  const std::string head = write_file(dir, "h.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  CHECK_THROWS_WITH(limoe::data::read_scan_file(head), Contains(head) && Contains("end_header"));
}

TEST_CASE("npy written by numpy: float32/64, C and Fortran order, big endian, 3/4/5 columns", "[data][scan_file]") {
  const fs::path dir = limoe::test::scratch_dir("npy");
  const std::string script =
      "import numpy as np, sys\n"
      "d = sys.argv[1]\n"
      "p = np.array([[1.5, -2.0, 0.25, 10, 3], [0.0, 4.75, -1.0, 0, 0], [-3.125, 0.0, 2.0, 255, 31]])\n"
      "np.save(d + '/f4_4.npy', p[:, :4].astype(np.float32))\n"
      "np.save(d + '/f8_5_fortran.npy', np.asfortranarray(p))\n"
      "np.save(d + '/be_3.npy', p[:, :3].astype('>f4'))\n"
      "np.save(d + '/i4.npy', p[:, :4].astype(np.int32))\n"
      "np.save(d + '/f4_6.npy', np.zeros((3, 6), np.float32))\n"
      "np.save(d + '/f4_1d.npy', np.zeros(6, np.float32))\n"
      "q = p[:, :4].astype(np.float32); q[2, 1] = np.nan; np.save(d + '/nan.npy', q)\n"
      "r = p.astype(np.float32); r[1, 4] = 1.5; np.save(d + '/ring.npy', r)\n"
      "b = open(d + '/f4_4.npy', 'rb').read(); open(d + '/short.npy', 'wb').write(b[:-4])\n";
  limoe::test::write_text(dir / "make.py", script);
  REQUIRE(std::system(("/usr/bin/python3 " + (dir / "make.py").string() + " " + dir.string()).c_str()) == 0);
  using limoe::data::read_scan_file;
  check_points(read_scan_file((dir / "f4_4.npy").string()), true, false);
  check_points(read_scan_file((dir / "f8_5_fortran.npy").string()), true, true);
  check_points(read_scan_file((dir / "be_3.npy").string()), false, false);
  const std::string i4 = (dir / "i4.npy").string(), f6 = (dir / "f4_6.npy").string(), f1 = (dir / "f4_1d.npy").string();
  CHECK_THROWS_WITH(read_scan_file(i4), Contains(i4) && Contains("<i4"));
  CHECK_THROWS_WITH(read_scan_file(f6), Contains(f6) && Contains("[3, 6]"));
  CHECK_THROWS_WITH(read_scan_file(f1), Contains(f1) && Contains("[6]"));
  const std::string nan = (dir / "nan.npy").string(), ring = (dir / "ring.npy").string(), s = (dir / "short.npy").string();
  CHECK_THROWS_WITH(read_scan_file(nan), Contains(nan) && Contains("point 2") && Contains("NaN in y"));
  CHECK_THROWS_WITH(read_scan_file(ring), Contains(ring) && Contains("point 1") && Contains("ring"));
  CHECK_THROWS_WITH(read_scan_file(s), Contains(s) && Contains("truncated"));
  const std::string junk = write_file(dir, "junk.npy", "not numpy at all");
  CHECK_THROWS_WITH(read_scan_file(junk), Contains(junk) && Contains("magic"));
}

TEST_CASE("scan file names: formats by extension, stems, unknown extensions", "[data][scan_file]") {
  using namespace limoe::data;
  CHECK(scan_file_format("/a/x.pcd.bin") == "nuscenes .pcd.bin");
  CHECK(scan_file_format("000001.bin") == "kitti .bin");
  CHECK(scan_file_format("x.pcd") == "pcd");
  CHECK(scan_file_stem("/a/b/x.pcd.bin") == "x");
  CHECK(scan_file_stem("x.npy") == "x");
  CHECK_FALSE(is_scan_file_name("x.las"));
  CHECK_THROWS_WITH(read_scan_file("/tmp/x.las"), Contains("/tmp/x.las") && Contains(".npy"));
  CHECK_THROWS_WITH(read_scan_file("/no/such/file.pcd"), Contains("/no/such/file.pcd"));
}

namespace {

// A version-1 .npy file with the given header dict and data bytes (no padding: the reader does
// not require numpy's 64-byte alignment).
std::string npy_by_hand(const std::string& dict, const std::string& data) {
  const std::string header = dict + "\n";
  std::string out = "\x93NUMPY\x01";
  out += '\0';
  put<uint16_t>(&out, static_cast<uint16_t>(header.size()));
  return out + header + data;
}

}  // namespace

// Found by fuzz/fuzz_pcd, fuzz_ply and fuzz_npy (docs/reliability.md section 8): a header count
// whose product with the record size overflowed passed the size check (then a huge allocation, a
// raw c10 message, or reads past the data), and WIDTH * HEIGHT overflowed a signed integer.
TEST_CASE("scan file headers whose counts overflow are refused naming the file", "[data][scan_file][reliability]") {
  using limoe::data::read_scan_file;
  const fs::path dir = limoe::test::scratch_dir("scan_header_overflow");
  std::string one;
  for (int k = 0; k < 3; ++k) put<float>(&one, 1.0f);
  // 2^62 points of 12 bytes: 2^62 * 12 wraps to 0 in 64 bits.
  const std::string pcd_bin = write_file(
      dir, "wrap.pcd",
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4611686018427387904\nHEIGHT 1\n"
      "POINTS 4611686018427387904\nDATA binary\n" + one);
  CHECK_THROWS_WITH(read_scan_file(pcd_bin), Contains(pcd_bin) && Contains("truncated PCD") &&
                                                 Contains("4611686018427387904 points of 12 bytes") && Contains("holds 12 bytes"));
  const std::string pcd_cells = write_file(
      dir, "cells.pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4611686018427387904\nHEIGHT 4\nDATA binary\n" + one);
  CHECK_THROWS_WITH(read_scan_file(pcd_cells), Contains(pcd_cells) && Contains("overflows"));
  const std::string pcd_ascii = write_file(dir, "ascii.pcd", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 1, "ascii") + "1 2 3\n");
  std::string huge_ascii = pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 1, "ascii");
  huge_ascii.replace(huge_ascii.find("WIDTH 1"), 7, "WIDTH 1000000000000");
  huge_ascii.replace(huge_ascii.find("POINTS 1"), 8, "POINTS 1000000000000");
  const std::string pcd_many = write_file(dir, "many.pcd", huge_ascii + "1 2 3\n");
  CHECK_THROWS_WITH(read_scan_file(pcd_many), Contains(pcd_many) && Contains("1000000000000 points") && Contains("at most 3 rows"));
  const std::string pcd_count = write_file(
      dir, "count.pcd", "FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1099511627776\nWIDTH 1\nDATA ascii\n1 2 3\n");
  CHECK_THROWS_WITH(read_scan_file(pcd_count), Contains(pcd_count) && Contains("'rgb'") && Contains("COUNT 1099511627776"));
  CHECK(read_scan_file(pcd_ascii).num_points() == 1);  // the same header with an honest count reads

  const std::string ply_head = "ply\nformat binary_little_endian 1.0\n";
  const std::string ply_props = "property float x\nproperty float y\nproperty float z\n";
  const std::string ply_wrap =
      write_file(dir, "wrap.ply", ply_head + "element vertex 1537228672809129302\n" + ply_props + "end_header\n" + one);
  CHECK_THROWS_WITH(read_scan_file(ply_wrap), Contains(ply_wrap) && Contains("truncated PLY") && Contains("1537228672809129302 vertices"));
  const std::string ply_before = write_file(
      dir, "before.ply",
      ply_head + "element extra 1537228672809129302\nproperty float a\nproperty float b\nproperty float c\nelement vertex 1\n" +
          ply_props + "end_header\n" + one);
  CHECK_THROWS_WITH(read_scan_file(ply_before), Contains(ply_before) && Contains("PLY element 'extra'"));
  const std::string ply_ascii = write_file(
      dir, "ascii.ply", "ply\nformat ascii 1.0\nelement vertex 1000000000000\n" + ply_props + "end_header\n1 2 3\n");
  CHECK_THROWS_WITH(read_scan_file(ply_ascii), Contains(ply_ascii) && Contains("1000000000000 vertices") && Contains("at most"));

  // 3689348814741910324 rows of 5 float32: rows * 5 overflows int64, rows * 20 wraps to 16 bytes.
  std::string sixteen;
  for (int k = 0; k < 4; ++k) put<float>(&sixteen, 1.0f);
  const std::string npy = write_file(
      dir, "wrap.npy", npy_by_hand("{'descr': '<f4', 'fortran_order': False, 'shape': (3689348814741910324, 5), }", sixteen));
  CHECK_THROWS_WITH(read_scan_file(npy), Contains(npy) && Contains("truncated .npy") && Contains("3689348814741910324 rows"));
  const std::string npy_ok = write_file(
      dir, "ok.npy", npy_by_hand("{'descr': '<f4', 'fortran_order': False, 'shape': (1, 4), }", sixteen));
  CHECK(read_scan_file(npy_ok).num_points() == 1);
}

// The .bin reader's rule (point_file.h kMaxPointCoordinate) now holds for .pcd, .ply and .npy too:
// 1e6 m, or a float64 beyond float's range (whose conversion to float was undefined behaviour,
// found by fuzz/fuzz_ply under UBSan), refuses the file naming it and the point.
TEST_CASE("pcd, ply and npy points beyond any LiDAR's range refuse the file", "[data][scan_file][reliability]") {
  using limoe::data::read_scan_file;
  const fs::path dir = limoe::test::scratch_dir("scan_far_points");
  const std::string pcd =
      write_file(dir, "far.pcd", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 2, "ascii") + "1 2 3\n1000000 0 0\n");
  CHECK_THROWS_WITH(read_scan_file(pcd), Contains(pcd) && Contains("point 1 has x = 1e+06") && Contains("<= 10000 m"));
  std::string ply = "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty double x\nproperty double y\n"
                    "property double z\nend_header\n";
  put<double>(&ply, 1.0);
  put<double>(&ply, 2.0);
  put<double>(&ply, 1e300);
  const std::string ply_path = write_file(dir, "far.ply", ply);
  CHECK_THROWS_WITH(read_scan_file(ply_path), Contains(ply_path) && Contains("point 0") && Contains("out-of-float-range value in z"));
  std::string far_z;
  for (double v : {1.0, 2.0, -20000.0}) put<double>(&far_z, v);
  const std::string npy = write_file(
      dir, "far.npy", npy_by_hand("{'descr': '<f8', 'fortran_order': False, 'shape': (1, 3), }", far_z));
  CHECK_THROWS_WITH(read_scan_file(npy), Contains(npy) && Contains("point 0 has z = -20000"));
}

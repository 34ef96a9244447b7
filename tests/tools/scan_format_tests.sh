#!/usr/bin/env bash
# The real fixture scans (a SemanticKITTI .bin and a nuScenes .pcd.bin) converted by numpy into
# .pcd (binary and ascii), .ply (binary little/big endian and ascii) and .npy copies: `infer` must
# write byte-identical predictions for every copy and the original, and `inspect` must read each.
# usage: scan_format_tests.sh <limoe_train> <fixtures dir> <checkpoint> <scratch dir>; exit 77 = skipped.
set -euo pipefail
exe=$1; fx=$2; ckpt=$3; dir=$4
kitti=$fx/squeezesegv3/sample_data/sequences/00/velodyne/000000.bin
nus=$fx/mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin
if [ ! -f "$kitti" ] || [ ! -f "$nus" ]; then echo "fixtures folder $fx absent: skipped"; exit 77; fi
rm -rf "$dir"; mkdir -p "$dir"
/usr/bin/python3 - "$kitti" "$nus" "$dir" <<'PY'
import sys, numpy as np
kitti, nus, out = sys.argv[1:4]
def write_pcd(path, cols, names, types, ascii):
    n = cols.shape[0]
    size = [np.dtype(t).itemsize for t in types]
    kind = {'f': 'F', 'i': 'I', 'u': 'U'}
    head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS %s\nSIZE %s\nTYPE %s\nCOUNT %s\nWIDTH %d\nHEIGHT 1\n"
            "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS %d\nDATA %s\n" % (" ".join(names), " ".join(map(str, size)),
            " ".join(kind[np.dtype(t).kind] for t in types), " ".join("1" for _ in names), n, n,
            "ascii" if ascii else "binary"))
    rec = np.zeros(n, dtype=[(nm, t) for nm, t in zip(names, types)])
    for k, nm in enumerate(names): rec[nm] = cols[:, k]
    with open(path, 'wb') as f:
        f.write(head.encode())
        if ascii:
            for r in rec: f.write((" ".join(repr(v.item()) for v in r) + "\n").encode())
        else:
            f.write(rec.tobytes())
def write_ply(path, cols, names, types, fmt):
    n = cols.shape[0]
    plytype = {'f4': 'float', 'f8': 'double', 'u2': 'ushort', 'u1': 'uchar'}
    head = "ply\nformat %s 1.0\nelement vertex %d\n" % (fmt, n)
    head += "".join("property %s %s\n" % (plytype[t], nm) for nm, t in zip(names, types)) + "end_header\n"
    order = '>' if fmt == 'binary_big_endian' else '<'
    rec = np.zeros(n, dtype=[(nm, order + t) for nm, t in zip(names, types)])
    for k, nm in enumerate(names): rec[nm] = cols[:, k]
    with open(path, 'wb') as f:
        f.write(head.encode())
        if fmt == 'ascii':
            for r in rec: f.write((" ".join(repr(v.item()) for v in r) + "\n").encode())
        else:
            f.write(rec.tobytes())
import os
for name, src, c in (("kitti", kitti, 4), ("nus", nus, 5)):
    p = np.fromfile(src, dtype=np.float32).reshape(-1, c)
    names = ["x", "y", "z", "intensity"] + (["ring"] if c == 5 else [])
    types = ["f4"] * 4 + (["u2"] if c == 5 else [])
    for fmt in ("bin", "pcd", "pcd_ascii", "ply", "ply_be", "ply_ascii", "npy", "npy_f8_fortran"):
        os.makedirs("%s/%s_%s" % (out, name, fmt), exist_ok=True)
    stem = "%s/%s_%%s/scan" % (out, name)
    open((stem % "bin") + (".bin" if c == 4 else ".pcd.bin"), "wb").write(open(src, "rb").read())
    # xyz in a shuffled field order with an extra field, as other tools write them
    write_pcd((stem % "pcd") + ".pcd", np.column_stack([p[:, 3], p[:, 2], p[:, 0], np.zeros(len(p)), p[:, 1]] +
              ([p[:, 4]] if c == 5 else [])), ["intensity", "z", "x", "rgb", "y"] + (["ring"] if c == 5 else []),
              ["f4", "f4", "f4", "u4", "f4"] + (["u2"] if c == 5 else []), False)
    write_pcd((stem % "pcd_ascii") + ".pcd", p, names, types, True)
    write_ply((stem % "ply") + ".ply", p, names, types, "binary_little_endian")
    write_ply((stem % "ply_be") + ".ply", p, names, types, "binary_big_endian")
    write_ply((stem % "ply_ascii") + ".ply", p, names, types, "ascii")
    np.save((stem % "npy") + ".npy", p)
    np.save((stem % "npy_f8_fortran") + ".npy", np.asfortranarray(p.astype(np.float64)))
PY
status=0
for name in kitti nus; do
  ref=""
  for d in "$dir"/${name}_*/; do
    fmt=$(basename "$d")
    file=$(ls "$d" | head -1)
    "$exe" inspect "$d$file" >"$dir/$fmt.inspect" 2>&1 || { cat "$dir/$fmt.inspect"; echo "inspect failed on $d$file"; status=1; }
    "$exe" infer --checkpoint "$ckpt" --input "$d" --out "$dir/out_$fmt" >"$dir/$fmt.log" 2>&1 ||
      { cat "$dir/$fmt.log"; echo "infer failed on $d"; status=1; continue; }
    [ -s "$dir/out_$fmt/scan.label" ] || { echo "no prediction for $fmt"; status=1; continue; }
    if [ -z "$ref" ]; then ref=$dir/out_${name}_bin/scan.label; fi
    if ! cmp -s "$ref" "$dir/out_$fmt/scan.label"; then echo "predictions of $fmt differ from the .bin original"; status=1;
    else echo "$fmt: identical to the original"; fi
  done
done
exit $status

#!/usr/bin/env bash
# Bad inputs of issue 18 that used to be accepted without a word, each given to the subcommand
# that met it; the error must be one paragraph naming the file (docs/reliability.md section 7):
#   camera_cut        inspect on a nuScenes-layout set whose camera image was cut off
#   zero_intrinsic    inspect on a set whose calibrated_sensor.json has an all-zero camera_intrinsic
#   eval_far          eval on a KITTI-layout set with a scan point at FLT_MAX (the reader refuses it)
#   infer_far_formats infer on .npy / .ply / .pcd scans with a point 10^6 m away
#   pretrain_huge_image  pretrain on a set whose front camera images claim 20000 x 10 pixels
# usage: bad_input_tests.sh <limoe_train> <scratch folder> <case> [checkpoint] [kitti data folder]
#        [pretrain config]
set -u
BIN=$1 DIR=$2 CASE=$3 CKPT=${4:-} DATA=${5:-} PRETRAIN_CFG=${6:-}
PY=/usr/bin/python3
rm -rf "$DIR/$CASE"
mkdir -p "$DIR/$CASE"
W=$DIR/$CASE

expect_error() {  # expect_error <text the message must hold> <command...>
  local text=$1; shift
  out=$("$@" 2>&1); rc=$?
  echo "$out"
  [ $rc -eq 1 ] || { echo "FAIL: expected exit 1, got $rc"; exit 1; }
  grep -qF -- "$text" <<<"$out" || { echo "FAIL: the message lacks: $text"; exit 1; }
  grep -qE "frame #0|Exception raised from" <<<"$out" && { echo "FAIL: a C++ backtrace leaked"; exit 1; }
}

gen_nuscenes() {  # gen_nuscenes [cameras]
  "$BIN" generate --out "$W/set" --scans 1 --layout nuscenes --cameras "${1:-1}" --azimuth-steps 240 >/dev/null ||
    { echo "FAIL: generate"; exit 1; }
  "$BIN" inspect "$W/set" >/dev/null || { echo "FAIL: the intact set does not inspect"; exit 1; }
}

case $CASE in
  camera_cut)
    gen_nuscenes
    img=$(find "$W/set/samples" -name '*.png' ! -name '*.mask.png' | head -1)
    [ -n "$img" ] || { echo "FAIL: no camera image generated"; exit 1; }
    size=$(stat -c %s "$img")
    truncate -s $((size / 2)) "$img"
    expect_error "limoe_train inspect: $img: image is truncated" "$BIN" inspect "$W/set"
    ;;
  zero_intrinsic)
    gen_nuscenes
    cs=$(find "$W/set" -name calibrated_sensor.json | head -1)
    "$PY" - "$cs" <<'PYEOF'
import json, sys
rows = json.load(open(sys.argv[1]))
for r in rows:
    if r.get("camera_intrinsic"):
        r["camera_intrinsic"] = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
json.dump(rows, open(sys.argv[1], "w"))
PYEOF
    expect_error "$cs" "$BIN" inspect "$W/set"
    grep -qF "camera_intrinsic is not a camera matrix" <<<"$out" || { echo "FAIL: no 'not a camera matrix'"; exit 1; }
    ;;
  eval_far)
    cp -r "$DATA" "$W/data"
    scan=$(find "$W/data" -path '*velodyne/*.bin' | sort | head -1)
    "$PY" -c '
import struct, sys
path = sys.argv[1]
data = bytearray(open(path, "rb").read())
data[3 * 16:3 * 16 + 4] = struct.pack("<f", 3.4e38)
open(path, "wb").write(data)' "$scan"
    expect_error "limoe_train eval: $scan: point 3 has x = 3.4e+38" \
      "$BIN" eval --checkpoint "$CKPT" --data "$W/data" --out "$W/eval.json" -q
    [ ! -e "$W/eval.json" ] || { echo "FAIL: eval wrote a result"; exit 1; }
    ;;
  infer_far_formats)
    "$PY" - "$W" <<'PYEOF'
import struct, sys
import numpy as np
d = sys.argv[1]
pts = np.array([[1, 2, 0.5, 0.3], [2, 1, 0.5, 0.3], [1e6, 0, 0, 0.3]], np.float32)
for fmt in ("npy", "ply", "pcd"):
    import os
    os.makedirs(f"{d}/{fmt}", exist_ok=True)
np.save(f"{d}/npy/000000.npy", pts)
head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + "".join(
    f"property float {n}\n" for n in "x y z intensity".split()) + "end_header\n"
open(f"{d}/ply/000000.ply", "wb").write(head.encode() + pts.tobytes())
head = ("VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\n"
        "POINTS 3\nDATA ascii\n")
open(f"{d}/pcd/000000.pcd", "w").write(head + "".join(" ".join(repr(float(v)) for v in p) + "\n" for p in pts))
PYEOF
    for fmt in npy ply pcd; do
      expect_error "limoe_train infer: $W/$fmt/000000.$fmt: point 2 has x = 1e+06" \
        "$BIN" infer --checkpoint "$CKPT" --input "$W/$fmt" --out "$W/pred_$fmt"
    done
    ;;
  pretrain_huge_image)
    gen_nuscenes 6
    # A PNG signature and an IHDR chunk claiming 20000 x 10 pixels, then the rest of a real PNG
    # file's length of zeros: the header is all the reader may look at before refusing it.
    img=$(find "$W/set/samples/CAM_FRONT" -name '*.png' ! -name '*.mask.png' | head -1)
    "$PY" -c '
import struct, sys
head = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + struct.pack(">II", 20000, 10)
open(sys.argv[1], "wb").write(head + bytes(256))' "$img"
    # (through the data loader: "limoe_train pretrain: data loader: building batch 0 ... failed: <file>: ...")
    expect_error "$img: image is 20000 x 10 pixels; expected 1 to 8192 per side" \
      "$BIN" pretrain --config "$PRETRAIN_CFG" -w "$W/run" --quiet --set init_from=null --set data.train.root="$W/set" \
      --set data.val=null --set train.num_workers=0 --set train.batch_size=1 --set train.max_steps=1
    grep -q "^limoe_train pretrain: " <<<"$out" || { echo "FAIL: no 'limoe_train pretrain: ' paragraph"; exit 1; }
    ;;
  *) echo "bad_input_tests.sh: unknown case $CASE"; exit 2 ;;
esac
echo "PASS $CASE"
exit 0

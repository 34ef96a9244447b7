#!/usr/bin/env bash
# Scans with coordinates no LiDAR measures (FLT_MAX, |x| = 1e6 m) or NaN given to infer: one
# paragraph "limoe_train infer: <file>: point N ..." naming the file, no C++ backtrace (issue 18
# saw a raw c10 error with "frame #0 ..." from the voxelizer for them); the reader refuses the
# file before any kernel sees it (docs/reliability.md section 7). An empty scan is predicted as
# an empty .label. (--debug keeping a c10 backtrace is the unit test "error text: c10 backtraces
# cut unless kept".)
# usage: no_backtrace.sh <limoe_train> <checkpoint> <scratch folder>
set -u
BIN=$1 CKPT=$2 DIR=$3
rm -rf "$DIR"
for kind in flt_max far nan; do
  mkdir -p "$DIR/$kind"
  python3 -c '
import struct, sys
kind, path = sys.argv[1], sys.argv[2]
ok = struct.pack("<4f", 1.0, 2.0, 0.5, 0.5)
bad = {"flt_max": struct.pack("<4f", 3.4e38, -3.4e38, 3.4e38, 0.5),
       "far": struct.pack("<4f", 1e6, 0.0, 0.0, 0.5),
       "nan": struct.pack("<4f", 1.0, float("nan"), 0.0, 0.5)}[kind]
open(path, "wb").write(ok * 3 + bad + ok)' "$kind" "$DIR/$kind/000000.bin"
  out=$("$BIN" infer --checkpoint "$CKPT" --input "$DIR/$kind" --out "$DIR/pred_$kind" 2>&1); rc=$?
  echo "$kind: $out"
  [ $rc -ne 0 ] || { echo "FAIL ($kind): accepted (predicted without an error)"; exit 1; }
  grep -qE "frame #0|Exception raised from" <<<"$out" && { echo "FAIL ($kind): the C++ backtrace leaked"; exit 1; }
  grep -qF "limoe_train infer: $DIR/$kind/000000.bin: point 3 " <<<"$out" ||
    { echo "FAIL ($kind): no 'limoe_train infer: <file>: point 3' paragraph"; exit 1; }
done
mkdir -p "$DIR/empty"
: > "$DIR/empty/000000.bin"
"$BIN" infer --checkpoint "$CKPT" --input "$DIR/empty" --out "$DIR/pred_empty" || { echo "FAIL: an empty scan was refused"; exit 1; }
[ -f "$DIR/pred_empty/000000.label" ] && [ ! -s "$DIR/pred_empty/000000.label" ] ||
  { echo "FAIL: no empty 000000.label for the empty scan"; exit 1; }
exit 0

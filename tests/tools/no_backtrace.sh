#!/usr/bin/env bash
# A LibTorch error reaches the user as one paragraph "limoe_train <subcommand>: ..." without the
# C++ backtrace, and with it under --debug (docs/reliability.md section 3). The input: a scan whose
# coordinates are FLT_MAX (issue 18 saw a raw c10 error with "frame #0 ..." for it).
# usage: no_backtrace.sh <limoe_train> <checkpoint> <scratch folder>
set -u
BIN=$1 CKPT=$2 DIR=$3
rm -rf "$DIR"
mkdir -p "$DIR/scans"
python3 -c 'import struct, sys; open(sys.argv[1], "wb").write(struct.pack("<4f", 3.4e38, -3.4e38, 3.4e38, 0.5) * 64)' \
  "$DIR/scans/000000.bin"
out=$("$BIN" infer --checkpoint "$CKPT" --input "$DIR/scans" --out "$DIR/pred" 2>&1); rc=$?
echo "$out"
[ $rc -ne 0 ] || { echo "(accepted: predicted without an error)"; exit 0; }
grep -qE "frame #0|Exception raised from" <<<"$out" && { echo "FAIL: the C++ backtrace leaked"; exit 1; }
grep -q "^limoe_train infer: " <<<"$out" || { echo "FAIL: no 'limoe_train infer: ' paragraph"; exit 1; }
dbg=$("$BIN" --debug infer --checkpoint "$CKPT" --input "$DIR/scans" --out "$DIR/pred" 2>&1)
echo "--- with --debug:"; echo "$dbg" | head -8
# The voxelizer refuses the coordinates with a c10 error: --debug shows its backtrace.
grep -q "Exception raised from" <<<"$dbg" || { echo "FAIL: --debug did not keep the backtrace"; exit 1; }
exit 0

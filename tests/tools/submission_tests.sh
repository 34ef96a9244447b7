#!/usr/bin/env bash
# End to end on the binary: a synthetic nuScenes-layout set, a tiny probe trained on it with
# data.val (best.ckpt beside last.ckpt, both plain files that survive cp -r), eval --tta 4 with
# mAcc, infer --submission nuscenes validated against the devkit's rules (names from the tables,
# uint8 ids 1..16, one per keyframe point, submission.json meta booleans), and the bad inputs.
# usage: submission_tests.sh <limoe_train> <source dir> <scratch folder>
set -u
BIN=$1 SRC=$2 WORK=$3/submission
PY=/usr/bin/python3
rm -rf "$WORK"
mkdir -p "$WORK"
fail() { echo "FAIL: $*"; for f in "$WORK"/*.log; do [ -f "$f" ] && { echo "--- $f"; tail -20 "$f"; }; done; exit 1; }
run() { local log=$1; shift; "$BIN" "$@" > "$WORK/$log.log" 2>&1; }

run gen generate --out "$WORK/nus" --scans 2 --layout nuscenes --azimuth-steps 240 --cameras 1 --seed 4 ||
  fail "generate"
run train probe --config "$SRC/configs/probe_minkunet34-tiny_linear-tiny_synthetic.json" --work-dir "$WORK/run" --quiet \
  --set init_from=null --set data.train.root="$WORK/nus" --set data.val.root="$WORK/nus" --set train.max_steps=2 \
  --set train.num_workers=0 || fail "probe training"
CK=$WORK/run/checkpoints
for f in last.ckpt best.ckpt best.json; do [ -f "$CK/$f" ] || fail "no $f"; done
[ -L "$CK/last.ckpt" ] && fail "last.ckpt is a symlink"
[ -L "$CK/best.ckpt" ] && fail "best.ckpt is a symlink"
cp -r "$WORK/run" "$WORK/run_copy" || fail "cp -r"
run eval_best eval --checkpoint "$WORK/run_copy/checkpoints/best.ckpt" --data "$WORK/nus" -q || fail "eval of the copied best.ckpt"
run eval_tta eval --checkpoint "$WORK/run_copy" --data "$WORK/nus" --tta 4 --out "$WORK/eval_tta.json" -q ||
  fail "eval --tta 4"
grep -q "TTA: 4 views" "$WORK/eval_tta.log" || fail "eval --tta 4 does not say so"
grep -q "mAcc" "$WORK/eval_tta.log" || fail "no mAcc line"
$PY -c "import json,sys; j=json.load(open(sys.argv[1])); assert j['tta']==4 and 'macc' in j and 'acc' in j, j.keys()" \
  "$WORK/eval_tta.json" || fail "eval JSON lacks tta / macc / acc"

run sub infer --checkpoint "$WORK/run" --input "$WORK/nus" --out "$WORK/sub" --submission nuscenes --tta 2 \
  --submission-classes "$SRC/configs/submission/synthetic_to_nuscenes.json" --use-camera true || fail "infer --submission nuscenes"
# The devkit's validate_submission rules, checked from the tables (stdlib only).
$PY - "$WORK/nus" "$WORK/sub" <<'PYEOF' || fail "the submission breaks the devkit's rules"
import json, os, sys
root, sub = sys.argv[1], sys.argv[2]
meta = json.load(open(os.path.join(sub, "test", "submission.json")))
keys = {"use_camera", "use_lidar", "use_radar", "use_map", "use_external"}
assert set(meta["meta"]) == keys, meta
assert all(type(meta["meta"][k]) is bool for k in keys), meta
assert meta["meta"]["use_camera"] is True and meta["meta"]["use_lidar"] is True
sd = json.load(open(os.path.join(root, "v1.0-mini", "sample_data.json")))
lidar = {r["token"]: r["filename"] for r in sd if r["is_key_frame"] and "LIDAR_TOP" in r["filename"]}
seg = {r["sample_data_token"]: r["filename"] for r in json.load(open(os.path.join(root, "v1.0-mini", "lidarseg.json")))}
folder = os.path.join(sub, "lidarseg", "test")
assert sorted(os.listdir(folder)) == sorted(t + "_lidarseg.bin" for t in lidar), os.listdir(folder)
for token, name in lidar.items():
    pred = open(os.path.join(folder, token + "_lidarseg.bin"), "rb").read()
    points = os.path.getsize(os.path.join(root, name)) // 20
    assert len(pred) == points == os.path.getsize(os.path.join(root, seg[token])), (token, len(pred), points)
    assert min(pred) >= 1 and max(pred) <= 16, (token, min(pred), max(pred))
PYEOF

# Bad input: one clear message naming the file / option.
check_fail() { local text=$1; shift; "$BIN" "$@" > "$WORK/bad.log" 2>&1 && fail "accepted: $*"; grep -qF -- "$text" "$WORK/bad.log" || fail "'$*' does not say '$text'"; }
check_fail "16 nuScenes classes" infer --checkpoint "$WORK/run" --input "$WORK/nus" --out "$WORK/sub2" --submission nuscenes
check_fail "$WORK/nus/samples/LIDAR_TOP" infer --checkpoint "$WORK/run" --input "$WORK/nus/samples/LIDAR_TOP" --out "$WORK/sub3" \
  --submission nuscenes
check_fail "SemanticKITTI" infer --checkpoint "$WORK/run" --input "$WORK/nus" --out "$WORK/sub4" --submission semantickitti
check_fail "--tta 0" eval --checkpoint "$WORK/run" --data "$WORK/nus" --tta 0
check_fail "--tta 33" infer --checkpoint "$WORK/run" --input "$WORK/nus" --out "$WORK/sub5" --tta 33
check_fail "--tta 3" export --checkpoint "$WORK/run" --out "$WORK/m.pt" --tta 3
run export export --checkpoint "$WORK/run" --out "$WORK/m.pt" --tta 4 || fail "export --tta 4"
grep -q "TTA 4 views baked in" "$WORK/export.log" || fail "export --tta 4 does not say so"
echo "submission tests passed"

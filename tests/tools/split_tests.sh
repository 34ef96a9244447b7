#!/usr/bin/env bash
# Built-in nuScenes splits end to end: a generated nuScenes-layout set whose scenes are renamed to
# chosen official names, `eval --split` on them, and `splits` files checked against counts made
# here from the tables.
# usage: split_tests.sh <limoe_train> <checkpoint> <scratch dir>
set -euo pipefail
exe=$1; ckpt=$2; dir=$3
rm -rf "$dir"; mkdir -p "$dir"
fail() { echo "FAIL: $*"; exit 1; }
"$exe" generate --out "$dir/nus" --scans 4 --layout nuscenes --azimuth-steps 240 --cameras 1 >/dev/null
# 4 scans, 10 per scene -> one scene; rename it to scene-0103 (val and mini_val).
/usr/bin/python3 - "$dir/nus" <<'PY'
import json, sys, glob
t = glob.glob(sys.argv[1] + "/v1.0-*/scene.json")[0]
s = json.load(open(t)); assert len(s) == 1, len(s)
s[0]["name"] = "scene-0103"; json.dump(s, open(t, "w"))
PY
"$exe" eval --checkpoint "$ckpt" --data "$dir/nus" --split val --out "$dir/val.json" -q >/dev/null
/usr/bin/python3 -c "import json,sys; j=json.load(open('$dir/val.json')); sys.exit(0 if j['scans']==4 and j['split']=='val' else 1)" ||
  fail "eval --split val should select the 4 scans of scene-0103"
"$exe" eval --checkpoint "$ckpt" --data "$dir/nus" --split mini_val -q >/dev/null || fail "eval --split mini_val"
out=$("$exe" eval --checkpoint "$ckpt" --data "$dir/nus" --split train -q 2>&1) && fail "eval --split train should fail"
grep -q "scene.json names none of its scenes" <<<"$out" || fail "unclear message: $out"
grep -q "scene-0103" <<<"$(cat "$dir/nus"/v1.0-*/scene.json)"

# splits: tables only (scene.json + sample.json), 12 train scenes of 3 samples + 2 val scenes.
mkdir -p "$dir/tables/v1.0-trainval"
/usr/bin/python3 - "$dir/tables/v1.0-trainval" "$(dirname "$0")/../../configs/splits/nuscenes/train.txt" <<'PY'
import json, sys
out, train = sys.argv[1], [l.strip() for l in open(sys.argv[2]) if l.strip()]
names = train[:12] + ["scene-0003", "scene-0012"]  # the first 12 train scenes, two val scenes
json.dump([{"token": "t%d" % i, "name": n} for i, n in enumerate(names)], open(out + "/scene.json", "w"))
json.dump([{"token": "s%d_%d" % (i, k), "scene_token": "t%d" % i} for i in range(len(names)) for k in range(3)],
          open(out + "/sample.json", "w"))
PY
"$exe" splits --data "$dir/tables" --split train --percent 25 --out "$dir/train_25.txt" | grep -q "9 of 36 scans (3 of 12 scenes)" ||
  fail "25 % of 12 scenes should keep 3 (the 4th, 8th, 12th)"
# k = 4: scenes 3, 7, 11 (0-based) with their samples, in sample.json order.
expected=$(printf 's%s_%s\n' 3 0 3 1 3 2 7 0 7 1 7 2 11 0 11 1 11 2)
[ "$(grep -v '^#' "$dir/train_25.txt")" = "$expected" ] || fail "train_25.txt: $(cat "$dir/train_25.txt")"
"$exe" splits --data "$dir/tables" --split val --percent 100 50 --out "$dir/val_splits" >/dev/null
[ "$(grep -vc '^#' "$dir/val_splits/val_100pct.txt")" = 6 ] || fail "val 100 %"
[ "$(grep -v '^#' "$dir/val_splits/val_50pct.txt" | head -1)" = s13_0 ] || fail "val 50 % keeps the 2nd val scene"
out=$("$exe" splits --data "$dir/tables" --split test --percent 10 --out "$dir/t.txt" 2>&1) && fail "no test scene: must fail"
grep -q "scene.json" <<<"$out" || fail "unclear message: $out"
echo "split tests passed"

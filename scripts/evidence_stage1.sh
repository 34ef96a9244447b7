#!/usr/bin/env bash
# Stage-1 evidence (docs/results.md, "Stage 1: linear probing"): on the synthetic world
# (nuscenes-like, nuScenes layout, 6 cameras), linear probing of each tiny net after stage-1
# pretraining vs. randomly initialised, 3 seeds (pretraining seed = probing seed). Writes
# $OUT/table.md (mean ± std over the seeds) and $OUT/runs.csv (every run).
#
#   scripts/evidence_stage1.sh                  # build/tools/limoe_train, all three nets
#   LIMOE_TRAIN=build-x/tools/limoe_train NETS="minkunet34" SEEDS="0" scripts/evidence_stage1.sh
#
# Budget: written for < 30 minutes on an idle 2-core machine (docs/results.md has the measured time).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BIN=$(realpath "${LIMOE_TRAIN:-$ROOT/build/tools/limoe_train}")
OUT=${OUT:-$ROOT/work_dirs/evidence_stage1}
NETS=${NETS:-"minkunet34 spvcnn34 frnet"}
SEEDS=${SEEDS:-"0 1 2"}
THREADS=${THREADS:-2}
TRAIN_SCANS=${TRAIN_SCANS:-16}
VAL_SCANS=${VAL_SCANS:-8}

[ -x "$BIN" ] || { echo "evidence_stage1: $BIN not found (build limoe_train or set LIMOE_TRAIN)" >&2; exit 1; }
# libgomp spin-waits by default; on a busy 2-core VM that cost 10-15x per step (docs/results.md).
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
mkdir -p "$OUT"
cd "$OUT"
# The configs name data/ and work_dirs/ relative to the working folder.
ln -sfn "$ROOT/configs" configs
T=(--threads "$THREADS")
log() { echo "[$(date +%H:%M:%S)] $*"; }
START=$(date +%s)
declare -A PHASE

t0=$(date +%s)
DATA=data/synthetic/nuscenes-like
if [ ! -f "$DATA/train/dataset.json" ]; then
  log "generate $TRAIN_SCANS train + $VAL_SCANS val scans (nuscenes-like, 6 cameras)"
  "$BIN" "${T[@]}" generate --out "$DATA/train" --preset nuscenes-like --layout nuscenes --cameras 6 \
      --scans "$TRAIN_SCANS" --seed 100 > /dev/null
  "$BIN" "${T[@]}" generate --out "$DATA/val" --preset nuscenes-like --layout nuscenes --cameras 6 \
      --scans "$VAL_SCANS" --seed 200 > /dev/null
fi
PHASE[generate]=$(( $(date +%s) - t0 ))

t0=$(date +%s)
TEACHER=work_dirs/pretrain-2d_smallcnn_tiny_synthetic
if [ ! -f "$TEACHER/eval.json" ]; then
  log "pretrain-2d: the small CNN teacher on the train images + masks"
  "$BIN" "${T[@]}" pretrain-2d -c configs/pretrain-2d_smallcnn_tiny_synthetic.json -w "$TEACHER" -q
fi
PHASE[pretrain-2d]=$(( $(date +%s) - t0 ))

echo "net,seed,init,miou,accuracy,seconds" > runs.csv
for net in $NETS; do
  for seed in $SEEDS; do
    t0=$(date +%s)
    PRE=work_dirs/pretrain_${net}_s${seed}
    if [ ! -f "$PRE/checkpoints/last.ckpt" ]; then
      log "pretrain $net seed $seed"
      "$BIN" "${T[@]}" pretrain -c "configs/pretrain_${net}-tiny_slidr-tiny_synthetic.json" -w "$PRE" -q \
          --set train.seed="$seed" --set init_from.path="$TEACHER/checkpoints/last.ckpt"
    fi
    PHASE[pretrain_${net}]=$(( ${PHASE[pretrain_${net}]:-0} + $(date +%s) - t0 ))
    for init in stage1 random; do
      t0=$(date +%s)
      W=work_dirs/probe_${net}_${init}_s${seed}
      if [ ! -f "$W/eval.json" ]; then
        log "probe $net ($init) seed $seed"
        if [ "$init" = stage1 ]; then
          src=(--set init_from.path="$PRE/checkpoints/last.ckpt")
        else
          src=(--set init_from=null)
        fi
        "$BIN" "${T[@]}" probe -c "configs/probe_${net}-tiny_linear-tiny_synthetic.json" -w "$W" -q \
            --set train.seed="$seed" "${src[@]}" > /dev/null
      fi
      dt=$(( $(date +%s) - t0 ))
      PHASE[probe_${net}]=$(( ${PHASE[probe_${net}]:-0} + dt ))
      python3 - "$W/eval.json" "$net" "$seed" "$init" "$dt" >> runs.csv <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]},{sys.argv[3]},{sys.argv[4]},{e['miou']:.2f},{e['accuracy']:.2f},{sys.argv[5]}")
PY
    done
  done
done
TOTAL=$(( $(date +%s) - START ))

{
  for k in "${!PHASE[@]}"; do echo "$k ${PHASE[$k]}"; done
} > phases.txt
python3 - "$TOTAL" "$(nproc)" "$(cut -d' ' -f1 /proc/loadavg)" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open("runs.csv")))
phases = dict(line.split() for line in open("phases.txt"))
def ms(vals):
    if len(vals) == 1:
        return f"{vals[0]:.1f}"
    return f"{statistics.mean(vals):.1f} ± {statistics.stdev(vals):.1f}"
out = ["| net (tiny) | seeds | random init: mIoU | stage 1: mIoU | gain (points) | random: acc. | stage 1: acc. |",
       "|---|---|---|---|---|---|---|"]
for net in dict.fromkeys(r["net"] for r in rows):
    r = [x for x in rows if x["net"] == net]
    get = lambda init, key: [float(x[key]) for x in r if x["init"] == init]
    rand, pre = get("random", "miou"), get("stage1", "miou")
    gains = [p - q for p, q in zip(pre, rand)]
    out.append(f"| {net} | {len(pre)} | {ms(rand)} | {ms(pre)} | {ms(gains)} | {ms(get('random', 'accuracy'))} | "
               f"{ms(get('stage1', 'accuracy'))} |")
out.append("")
out.append(f"Wall time {int(sys.argv[1]) // 60} min {int(sys.argv[1]) % 60} s on {sys.argv[2]} cores "
           f"(load average at the end {sys.argv[3]}); per phase (s): " +
           ", ".join(f"{k} {v}" for k, v in sorted(phases.items())))
open("table.md", "w").write("\n".join(out) + "\n")
print("\n".join(out))
PY
log "wrote $OUT/table.md and $OUT/runs.csv"

#!/usr/bin/env bash
# Stage-1 training throughput (docs/benchmarks.md, "Stage 1"): scans/s of `limoe_train pretrain`
# for each net at tiny and at paper size, the share of a step spent waiting for data, and the
# speed-up of `--nproc 2` over one process on this machine. Synthetic world (nuscenes-like,
# nuScenes layout, 6 cameras), the built-in small-CNN teacher (random weights: throughput does not
# depend on them), superpixels from a disk cache filled by a warm-up run. Writes $OUT/table.md.
#
#   scripts/bench_stage1.sh                         # build/tools/limoe_train, all nets, both sizes
#   NETS="minkunet34" SIZES="paper" STEPS_PAPER=4 scripts/bench_stage1.sh
#
# A benchmark, not a test: it prints figures and never fails on time.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BIN=$(realpath "${LIMOE_TRAIN:-$ROOT/build/tools/limoe_train}")
OUT=${OUT:-$ROOT/work_dirs/bench_stage1}
NETS=${NETS:-"minkunet34 spvcnn34 frnet"}
SIZES=${SIZES:-"tiny paper"}
BATCH=${BATCH:-2}
STEPS_TINY=${STEPS_TINY:-24}
STEPS_PAPER=${STEPS_PAPER:-8}
NPROC_STEPS=${NPROC_STEPS:-16}
SCANS=${SCANS:-8}

[ -x "$BIN" ] || { echo "bench_stage1: $BIN not found (build limoe_train or set LIMOE_TRAIN)" >&2; exit 1; }
mkdir -p "$OUT/runs"
cd "$OUT"
ln -sfn "$ROOT/configs" configs
log() { echo "[$(date +%H:%M:%S)] $*"; }

DATA=data/synthetic/nuscenes-like
if [ ! -f "$DATA/train/dataset.json" ]; then
  log "generate $SCANS scans (nuscenes-like, 6 cameras)"
  "$BIN" --threads 2 generate --out "$DATA/train" --preset nuscenes-like --layout nuscenes --cameras 6 \
      --scans "$SCANS" --seed 100 > /dev/null
fi

# The paper-size nets are the base configs' block counts and width (docs/architecture.md section 6).
paper_set() {
  case "$1" in
    frnet) echo "--set model.backbone.width=1.0 --set model.backbone.stage_blocks=[3,4,6,3]" ;;
    *) echo "--set model.backbone.width=1.0 --set model.backbone.encoder_blocks=[2,3,4,6] --set model.backbone.decoder_blocks=[2,2,2,2]" ;;
  esac
}

# run NAME NET SIZE STEPS THREADS [extra pretrain args...]: one pretraining run into runs/NAME
# (THREADS 0: limoe_train's default, which --nproc splits between the ranks).
run() {
  local name=$1 net=$2 size=$3 steps=$4 threads=$5
  shift 5
  local extra=()
  [ "$size" = paper ] && read -r -a extra <<< "$(paper_set "$net")"
  rm -rf "runs/$name"
  "$BIN" --threads "$threads" pretrain -c "configs/pretrain_${net}-tiny_slidr-tiny_synthetic.json" -w "runs/$name" -q "$@" \
      --set init_from=null --set data.val=null --set pretrain.superpixel_cache=superpixels \
      --set train.max_steps="$steps" --set train.batch_size="$BATCH" --set train.log_every=2 \
      --set train.checkpoint.at_end=false "${extra[@]}" > "runs/$name.log" 2>&1 ||
    { echo "bench_stage1: run $name failed, see $OUT/runs/$name.log" >&2; tail -5 "runs/$name.log" >&2; exit 1; }
}

# summary NAME: scans/s and data/compute ms per step over the log lines after the first (warm-up).
summary() {
  /usr/bin/python3 - "runs/$1/metrics.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
rows = [r for r in rows if "throughput" in r][1:]
if not rows:
    sys.exit("no timed log lines after the warm-up in " + sys.argv[1])
n = len(rows)
tp = sum(r["throughput"] for r in rows) / n
data = sum(r["data_time"] for r in rows) / n * 1e3
comp = sum(r["compute_time"] for r in rows) / n * 1e3
print(f"{tp:.2f} {data:.1f} {comp:.0f} {100 * data / (data + comp):.1f}")
PY
}

log "warm-up: fill the superpixel cache (tiny minkunet34, one pass over the scans)"
run warmup minkunet34 tiny $(( (SCANS + BATCH - 1) / BATCH )) 2

{
  echo "| net | size | params | batch | scans/s | data ms / step | compute ms / step | data share |"
  echo "|---|---|---:|---:|---:|---:|---:|---:|"
} > table.md
for net in $NETS; do
  for size in $SIZES; do
    steps=$STEPS_TINY
    [ "$size" = paper ] && steps=$STEPS_PAPER
    log "pretrain $net ($size), $steps steps at batch $BATCH, 2 threads"
    run "${net}_${size}" "$net" "$size" "$steps" 2
    read -r tp data comp share <<< "$(summary "${net}_${size}")"
    extra=()
    [ "$size" = paper ] && read -r -a extra <<< "$(paper_set "$net")"
    params=$("$BIN" models --config "configs/pretrain_${net}-tiny_slidr-tiny_synthetic.json" --json "${extra[@]}" |
      /usr/bin/python3 -c "import json, sys; print(f\"{json.load(sys.stdin)[0]['parameters']:,}\")")
    echo "| $net | $size | ${params:-?} | $BATCH | $tp | $data | $comp | $share % |" >> table.md
  done
done

log "data parallel: tiny minkunet34, --nproc 1 (2 threads) vs --nproc 2 (1 thread each), $NPROC_STEPS steps"
run nproc1 minkunet34 tiny "$NPROC_STEPS" 2 --nproc 1
run nproc2 minkunet34 tiny "$NPROC_STEPS" 0 --nproc 2
read -r tp1 _ c1 _ <<< "$(summary nproc1)"
read -r tp2 _ c2 _ <<< "$(summary nproc2)"
{
  echo
  echo "| run | scans/s (global) | compute ms / step |"
  echo "|---|---:|---:|"
  echo "| 1 process, 2 threads, batch $BATCH | $tp1 | $c1 |"
  echo "| 2 processes, 1 thread each, batch $BATCH per rank | $tp2 | $c2 |"
  echo
  echo "--nproc 2 speed-up: $(/usr/bin/python3 -c "print(f'{$tp2 / $tp1:.2f}x')")"
  echo
  echo "Load average at the end: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores; $(date -u +%Y-%m-%dT%H:%MZ)."
} >> table.md
cat table.md
log "wrote $OUT/table.md"

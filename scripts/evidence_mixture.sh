#!/usr/bin/env bash
# Evidence for stages 2 and 3 (docs/results.md, "CML/SMS"): on the synthetic world with 1 % of the
# labels, random init vs single-view stage 1 vs + CML vs + CML + SMS (the paper's Table 1 ordering)
# and the expert-subset ablations of CML and SMS, each downstream run with 3 seeds; writes
# <out>/tables.md and <out>/results.json.
#
#   scripts/evidence_mixture.sh [--out DIR] [--bin build/tools/limoe_train] [--seeds "0 1 2"]
#                               [--quick]   (a smoke run: few steps, few scans; not evidence)
#
# Steps (each skipped when its output exists, so a rerun resumes):
#   1. generate 300 training scans (seed 0) and 40 validation scans (seed 1000), nuscenes-like,
#      one camera, SemanticKITTI layout;
#   2. pretrain-2d: the small image encoder on the training masks (the image teacher);
#   3. stage 1 (pretrain) of tiny FRNet, MinkUNet-34 and SPVCNN against it (one seed);
#   4. CML: a student of each view with all three experts, and voxel students with each pair of
#      experts (one seed);
#   5. downstream at 1 % (3 labelled scans), seeds 0 1 2: MinkUNet fine-tuned from random / stage 1 /
#      CML (all experts, and each pair), and SMS of the three CML students (and each pair).
set -euo pipefail

OUT=work_dirs/evidence_mixture
BIN=build/tools/limoe_train
SEEDS="0 1 2"
QUICK=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) OUT="$2"; shift 2 ;;
    --bin) BIN="$2"; shift 2 ;;
    --seeds) SEEDS="$2"; shift 2 ;;
    --quick) QUICK=1; shift ;;
    -h|--help) sed -n 2,18p "$0"; exit 0 ;;
    *) echo "evidence_mixture.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
HERE="$(cd "$(dirname "$0")/.." && pwd)"
PY=/usr/bin/python3
[[ -x "$BIN" ]] || { echo "evidence_mixture.sh: $BIN not found (build limoe_train first)" >&2; exit 1; }
BIN="$(cd "$(dirname "$BIN")" && pwd)/$(basename "$BIN")"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
cd "$HERE"
export OPENBLAS_NUM_THREADS=1   # ATen owns the 2 cores (docs/toolchain.md section 8)
# libgomp spin-waits by default; with the loader thread's team and a busy VM that cost 10-15x per
# step (docs/results.md). PASSIVE makes waiting threads sleep.
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
T="--threads 2"

# Sizes (the evidence run) and the --quick smoke sizes.
if [[ $QUICK == 1 ]]; then
  N_TRAIN=40; N_VAL=4; STEPS_2D=20; STEPS_S1=10; STEPS_CML=6; STEPS_DOWN=10; PERCENT=10
else
  N_TRAIN=300; N_VAL=40; STEPS_2D=300; STEPS_S1=300; STEPS_CML=150; STEPS_DOWN=150; PERCENT=1
fi

log() { echo "[evidence $(date +%H:%M:%S)] $*" >&2; }
t_start=$(date +%s)

# ---------- 1. data ----------
if [[ ! -f "$OUT/data/train/dataset.json" ]]; then
  log "generating $N_TRAIN training scans"
  "$BIN" $T generate --out "$OUT/data/train" --preset nuscenes-like --layout kitti --scans $N_TRAIN --seed 0 --cameras 1 >/dev/null
fi
if [[ ! -f "$OUT/data/val/dataset.json" ]]; then
  log "generating $N_VAL validation scans"
  "$BIN" $T generate --out "$OUT/data/val" --preset nuscenes-like --layout kitti --scans $N_VAL --seed 1000 --cameras 1 >/dev/null
fi
TRAIN="$OUT/data/train"; VAL="$OUT/data/val"

# Every run is a shipped synthetic-world config (configs/*-tiny*_synthetic.json, the settings the demo
# runs too) with only this script's sizes, seeds and paths set on top.
size() {  # size <steps> <seed>: the --set arguments of a run's length and seed
  echo --set train.max_steps=$1 --set train.num_workers=1 --set train.seed=$2 --set train.log_every=10
}
run() {  # run <name> <subcommand> <config> [args...]: skipped when <name>/done exists
  local name="$1" cmd="$2" cfg="$3"; shift 3
  local dir="$OUT/runs/$name"
  if [[ -f "$dir/done" ]]; then return 0; fi
  local t0=$(date +%s)
  mkdir -p "$dir"
  local TIMEFORMAT="%R %U %S"  # wall, user, sys seconds (CPU time says what an idle machine would take)
  local rc=0
  { time "$BIN" $T "$cmd" --config "$cfg" --work-dir "$dir" --quiet "$@" >"$dir/stdout.txt" 2>"$dir/log.txt"; } \
    2>"$dir/time.txt" || rc=$?
  if [[ $rc != 0 ]]; then
    echo "evidence_mixture.sh: $name failed (exit $rc); see $dir/log.txt" >&2
    tail -5 "$dir/log.txt" >&2
    exit 1
  fi
  echo $(( $(date +%s) - t0 )) >"$dir/done"
  log "$name: $(cat "$dir/done") s (wall user sys: $(cat "$dir/time.txt"))"
}
ckpt() { echo "$OUT/runs/$1/checkpoints/last.ckpt"; }

# ---------- 2. image teacher ----------
run pretrain2d pretrain-2d configs/pretrain-2d_smallcnn_tiny_synthetic.json $(size $STEPS_2D 0) \
  --set data.train.root="$TRAIN" --set data.val=null

# ---------- 3. stage 1 ----------
for net in frnet minkunet34 spvcnn34; do
  run "pretrain_$net" pretrain "configs/pretrain_$net-tiny_slidr-tiny_synthetic.json" $(size $STEPS_S1 0) \
    --set data.train.root="$TRAIN" --set pretrain.superpixel_cache="$OUT/superpixels" \
    --set init_from.path="$(ckpt pretrain2d)"
done

# ---------- 4. CML ----------
declare -A VIEW=([frnet]=range [minkunet34]=voxel [spvcnn34]=point)
cml_run() {  # cml_run <name> <student net> <config suffix: "" or -<view>-<view>>
  run "$1" cml "configs/cml_$2-tiny_moe-tiny$3_synthetic.json" $(size $STEPS_CML 0) \
    --set data.train.root="$TRAIN" --set cml.superpixel_cache="$OUT/superpixels" \
    --set model.experts.range.init_from.path="$(ckpt pretrain_frnet)" \
    --set model.experts.voxel.init_from.path="$(ckpt pretrain_minkunet34)" \
    --set model.experts.point.init_from.path="$(ckpt pretrain_spvcnn34)" \
    --set model.student.init_from.path="$(ckpt pretrain_$2)"
}
for s in minkunet34 frnet spvcnn34; do cml_run "cml_$s" $s ""; done
for pair in voxel-point range-voxel range-point; do cml_run "cml_minkunet34_$pair" minkunet34 "-$pair"; done

# ---------- 5. downstream at 1 % ----------
DATA_DOWN=(--set data.train.root="$TRAIN" --set data.train.percent=$PERCENT --set data.val.root="$VAL")
# init_from_piece <stage1|cml> <checkpoint>: a downstream init_from, the key maps of the shipped
# configs/_base_/init/from-<init>-backbone.json (as the probe and fine-tuning configs compose them).
init_from_piece() { "$BIN" config "configs/_base_/init/from-$1-backbone.json" --set path="$2"; }
ft_run() {  # ft_run <name> <seed> <init_from JSON or null>
  run "$1" finetune configs/finetune_minkunet34-tiny_1pct-tiny_synthetic.json $(size $STEPS_DOWN $2) "${DATA_DOWN[@]}" \
    --set init_from="$3"
}
declare -A SMS_CONFIG=([range-voxel-point]=frnet-minkunet34-spvcnn34 [voxel-point]=minkunet34-spvcnn34
                       [range-voxel]=frnet-minkunet34 [range-point]=frnet-spvcnn34)
sms_run() {  # sms_run <name> <seed> <nets: range-voxel-point or a pair>
  run "$1" sms "configs/sms_${SMS_CONFIG[$3]}-tiny_moe-tiny-1pct_synthetic.json" $(size $STEPS_DOWN $2) "${DATA_DOWN[@]}" \
    --set model.nets.range.init_from.path="$(ckpt cml_frnet)" \
    --set model.nets.voxel.init_from.path="$(ckpt cml_minkunet34)" \
    --set model.nets.point.init_from.path="$(ckpt cml_spvcnn34)"
}
for seed in $SEEDS; do
  ft_run "ft_random_s$seed" $seed null
  ft_run "ft_stage1_s$seed" $seed "$(init_from_piece stage1 "$(ckpt pretrain_minkunet34)")"
  for c in cml_minkunet34 cml_minkunet34_voxel-point cml_minkunet34_range-voxel cml_minkunet34_range-point; do
    ft_run "ft_${c}_s$seed" $seed "$(init_from_piece cml "$(ckpt $c)")"
  done
  sms_run "sms_all_s$seed" $seed range-voxel-point
  for pair in voxel-point range-voxel range-point; do sms_run "sms_${pair}_s$seed" $seed $pair; done
done
# Expert loadings of the main CML run (eval gates on 40 training scans) and of SMS seed 0.
first_seed=${SEEDS%% *}
[[ -f "$OUT/runs/cml_minkunet34/loadings/cml_beam_eval.csv" ]] || \
  "$BIN" $T analyze --run "$OUT/runs/cml_minkunet34" --max-scans 40 >/dev/null 2>"$OUT/runs/cml_minkunet34/analyze.txt"

log "total $(( $(date +%s) - t_start )) s"

# ---------- tables ----------
"$PY" - "$OUT" "$SEEDS" <<'EOF'
import json, os, statistics, sys
out, seeds = sys.argv[1], sys.argv[2].split()
def miou(run):
    p = os.path.join(out, "runs", run, "eval.json")
    return json.load(open(p))["miou"] if os.path.exists(p) else None
def cell(name):
    v = [miou(f"{name}_s{s}") for s in seeds]
    v = [x for x in v if x is not None]
    if not v: return "n/a", None
    m = statistics.mean(v); sd = statistics.stdev(v) if len(v) > 1 else 0.0
    return f"{m:.2f} ± {sd:.2f}", {"mean": m, "std": sd, "runs": v}
def secs(run):
    p = os.path.join(out, "runs", run, "done")
    return int(open(p).read()) if os.path.exists(p) else 0
res = {}
lines = ["# CML / SMS evidence (synthetic world, 1 % labels)", "",
         f"mIoU (%) on {out}/data/val, mean ± std over seeds {' '.join(seeds)}.", "",
         "## Table 1 ordering (MinkUNet downstream; SMS = three nets)", "",
         "| init | downstream | mIoU |", "|---|---|---|"]
for label, down, run in [("random", "MinkUNet fine-tune", "ft_random"), ("stage 1 (image-to-LiDAR)", "MinkUNet fine-tune", "ft_stage1"),
                         ("+ CML (range + voxel + point experts)", "MinkUNet fine-tune", "ft_cml_minkunet34"),
                         ("+ CML + SMS", "SMS: FRNet + MinkUNet + SPVCNN (MoE)", "sms_all")]:
    c, r = cell(run); res[run] = r
    lines.append(f"| {label} | {down} | {c} |")
lines += ["", "## Expert subsets in CML (MinkUNet student, fine-tuned alone)", "",
          "| experts | mIoU |", "|---|---|"]
for label, run in [("none (stage 1 only)", "ft_stage1"), ("voxel + point", "ft_cml_minkunet34_voxel-point"),
                   ("range + voxel", "ft_cml_minkunet34_range-voxel"), ("range + point", "ft_cml_minkunet34_range-point"),
                   ("range + voxel + point", "ft_cml_minkunet34")]:
    c, r = cell(run); res[run] = r
    lines.append(f"| {label} | {c} |")
lines += ["", "## Expert subsets in SMS (nets from their CML students)", "",
          "| nets | mIoU (fused) | per-net mIoU inside the mixture (seed 0) |", "|---|---|---|"]
for label, run in [("voxel + point", "sms_voxel-point"), ("range + voxel", "sms_range-voxel"),
                   ("range + point", "sms_range-point"), ("range + voxel + point", "sms_all")]:
    c, r = cell(run); res[run] = r
    p = os.path.join(out, "runs", f"{run}_s{seeds[0]}", "eval.json")
    nets = ", ".join(f"{k} {v['miou']:.2f}" for k, v in json.load(open(p))["nets"].items()) if os.path.exists(p) else "n/a"
    lines.append(f"| {label} | {c} | {nets} |")
def cpu(run):
    p = os.path.join(out, "runs", run, "time.txt")
    if not os.path.exists(p): return 0.0
    w = open(p).read().split()
    return float(w[1]) + float(w[2]) if len(w) >= 3 else 0.0
runs = [d for d in os.listdir(os.path.join(out, "runs")) if os.path.isdir(os.path.join(out, "runs", d))]
total = sum(secs(d) for d in runs)
total_cpu = sum(cpu(d) for d in runs)
lines += ["", f"Wall time of all runs: {total / 60:.1f} min; CPU time {total_cpu / 60:.1f} min "
          f"(2 threads: about {total_cpu / 120:.1f} min of wall time on an idle 2-core machine)."]
open(os.path.join(out, "tables.md"), "w").write("\n".join(lines) + "\n")
json.dump(res, open(os.path.join(out, "results.json"), "w"), indent=2)
print("\n".join(lines))
EOF

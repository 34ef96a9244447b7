#!/usr/bin/env bash
# Fault scenarios of a training run (docs/reliability.md section 5), on the tiny probe of the eval
# tests: a second run on a locked work folder, SIGTERM / SIGINT (checkpoint saved, exit 143 / 130,
# --resume auto continues), kill -9 (stale *.tmp.* removed by the next run, resume works), a
# checkpoint write that fails (file size limit: EFBIG, the same path as ENOSPC) keeps the previous
# checkpoint, and export on a "full disk" (no SIGABRT, no temporary file left).
# usage: fault_tests.sh <limoe_train> <probe config> <data root> <scratch folder> <scenario>
set -u
BIN=$1 CONFIG=$2 DATA=$3 SCRATCH=$4 SCENARIO=$5
WORK=$SCRATCH/$SCENARIO
rm -rf "$WORK"
mkdir -p "$WORK"
# Runs still alive when the script ends (a failed check) are killed by pid.
trap 'p=$(jobs -p); [ -n "$p" ] && kill -KILL $p 2>/dev/null' EXIT
fail() { echo "FAIL ($SCENARIO): $*"; for f in "$WORK"/*.log; do [ -f "$f" ] && { echo "--- $f"; tail -20 "$f"; }; done; exit 1; }

# A long probe run (stopped by the test); extra arguments go last. It execs, so call it in a
# subshell, "(train ...) &": then $! is limoe_train itself, which the signals must reach.
train() {
  exec "$BIN" --threads 1 probe --config "$CONFIG" --work-dir "$WORK/run" --quiet --set init_from=null \
    --set data.train.root="$DATA" --set data.val=null --set train.max_steps=100000 --set train.num_workers=0 \
    --set train.log_every=1 --set train.checkpoint.every=0 "$@"
}
# Waits until the run's metrics log has at least $1 lines (steps done), at most 180 s.
wait_steps() {
  for _ in $(seq 1 1800); do
    [ -f "$WORK/run/metrics.jsonl" ] && [ "$(wc -l < "$WORK/run/metrics.jsonl")" -ge "$1" ] && return 0
    sleep 0.1
  done
  return 1
}
# Waits for text in a log file, at most 180 s.
wait_text() {
  for _ in $(seq 1 1800); do grep -qF -- "$2" "$1" 2>/dev/null && return 0; sleep 0.1; done
  return 1
}
# Stops a background run with a signal and returns its exit code.
stop_with() {
  kill -"$1" "$2"
  wait "$2"
}

case $SCENARIO in
  lock)
    (train) > "$WORK/a.log" 2>&1 &
    A=$!
    wait_steps 1 || fail "the first run made no step"
    (train --resume auto) > "$WORK/b.log" 2>&1
    rc=$?
    [ $rc -ne 0 ] || fail "a second run on the same work folder was accepted"
    grep -q "another training run is using this folder" "$WORK/b.log" || fail "the refusal does not say why"
    grep -q "$WORK/run" "$WORK/b.log" || fail "the refusal does not name the folder"
    grep -q "pid $A" "$WORK/b.log" || fail "the refusal does not name the owner's pid $A"
    stop_with TERM $A
    ;;
  sigterm | sigint)
    SIG=TERM CODE=143
    [ "$SCENARIO" = sigint ] && SIG=INT CODE=130
    (train) > "$WORK/a.log" 2>&1 &
    A=$!
    wait_steps 2 || fail "the run made no step"
    stop_with $SIG $A
    rc=$?
    [ $rc -eq $CODE ] || fail "exit $rc after SIG$SIG, expected $CODE"
    grep -q "checkpoint saved to" "$WORK/a.log" || fail "no 'checkpoint saved' message"
    [ -e "$WORK/run/checkpoints/last.ckpt" ] || fail "no last.ckpt after SIG$SIG"
    ls "$WORK"/run/checkpoints/*.tmp.* 2>/dev/null && fail "temporary files left"
    # --resume auto continues from that checkpoint
    (train --resume auto) > "$WORK/b.log" 2>&1 &
    B=$!
    wait_text "$WORK/b.log" "resumed from" || fail "the second run did not resume"
    stop_with $SIG $B
    rc=$?
    [ $rc -eq $CODE ] || fail "the resumed run: exit $rc after SIG$SIG, expected $CODE"
    ;;
  kill9)
    (train) > "$WORK/a.log" 2>&1 &
    A=$!
    wait_steps 2 || fail "the run made no step"
    stop_with TERM $A   # a checkpoint to resume from
    (train --resume auto --set train.checkpoint.every=1) > "$WORK/b.log" 2>&1 &
    B=$!
    wait_text "$WORK/b.log" "resumed from" || fail "the second run did not resume"
    sleep 1
    stop_with KILL $B
    # What a kill during a save leaves (made by hand so the test does not depend on timing):
    head -c 100000 /dev/urandom > "$WORK/run/checkpoints/step_99999999.ckpt.tmp.4242"
    (train --resume auto) > "$WORK/c.log" 2>&1 &
    C=$!
    wait_text "$WORK/c.log" "resumed from" || fail "no resume after kill -9"
    stop_with TERM $C
    grep -q "stale temporary file" "$WORK/c.log" || fail "the stale temporary file was not reported"
    grep -q "step_99999999.ckpt.tmp.4242" "$WORK/c.log" || fail "the removed file is not named"
    [ -e "$WORK/run/checkpoints/step_99999999.ckpt.tmp.4242" ] && fail "the stale temporary file is still there"
    ;;
  enospc)
    (train) > "$WORK/a.log" 2>&1 &
    A=$!
    wait_steps 2 || fail "the run made no step"
    stop_with TERM $A
    before=$(readlink "$WORK/run/checkpoints/last.ckpt")
    sum_before=$(md5sum < "$WORK/run/checkpoints/$before")
    # A 64 KiB file size limit: the checkpoint write fails with EFBIG (SIGXFSZ ignored), as on a
    # full disk (ENOSPC) the same write fails.
    (trap '' XFSZ; ulimit -f 64; exec "$BIN" --threads 1 probe --config "$CONFIG" --work-dir "$WORK/run" --quiet \
      --set init_from=null --set data.train.root="$DATA" --set data.val=null --set train.max_steps=100000 \
      --set train.num_workers=0 --set train.log_every=1 --set train.checkpoint.every=1 --resume auto) > "$WORK/b.log" 2>&1
    rc=$?
    [ $rc -eq 1 ] || fail "exit $rc when the checkpoint cannot be written, expected 1"
    grep -q "not saved" "$WORK/b.log" || fail "the failed save is not reported"
    grep -q "File too large" "$WORK/b.log" || fail "the OS's reason is not given"
    grep -q "previous checkpoint is intact" "$WORK/b.log" || fail "the kept checkpoint is not named"
    ls "$WORK"/run/checkpoints/*.tmp.* 2>/dev/null && fail "temporary files left"
    [ "$(readlink "$WORK/run/checkpoints/last.ckpt")" = "$before" ] || fail "last.ckpt moved"
    [ "$(md5sum < "$WORK/run/checkpoints/$before")" = "$sum_before" ] || fail "the previous checkpoint changed"
    # ... and it still loads: the run resumes from it
    (train --resume auto) > "$WORK/c.log" 2>&1 &
    C=$!
    wait_text "$WORK/c.log" "resumed from" || fail "no resume from the kept checkpoint"
    stop_with TERM $C
    ;;
  export_full)
    (train) > "$WORK/a.log" 2>&1 &
    A=$!
    wait_steps 1 || fail "the run made no step"
    stop_with TERM $A
    (trap '' XFSZ; ulimit -f 16; exec "$BIN" export --checkpoint "$WORK/run" --out "$WORK/model.pt") > "$WORK/b.log" 2>&1
    rc=$?
    [ $rc -eq 1 ] || fail "export on a full disk: exit $rc, expected 1 (134 = SIGABRT)"
    grep -q "limoe_train export: $WORK/model.pt: write failed: File too large" "$WORK/b.log" || fail "unclear message"
    ls "$WORK"/model.pt* 2>/dev/null && fail "export left a file"
    "$BIN" export --checkpoint "$WORK/run" --out "$WORK/model.pt" > "$WORK/c.log" 2>&1 || fail "export without the limit failed"
    ;;
  *)
    fail "unknown scenario"
    ;;
esac
echo "ok: $SCENARIO"
exit 0

#!/usr/bin/env python3
"""Self time per op of a LibTorch profiler trace (bench_backbones --profile): the chrome-trace
events of each thread nested by their time spans, each op's own time without the ops it called.

    /usr/bin/python3 scripts/profile_ops.py DIR/frnet_nuscenes_bf16.trace.json [--top 25]
"""
import argparse, collections, json

ap = argparse.ArgumentParser()
ap.add_argument("trace")
ap.add_argument("--top", type=int, default=25)
a = ap.parse_args()
text = open(a.trace).read().rstrip()
try:
    raw = json.loads(text)
except json.JSONDecodeError:
    # LibTorch 1.13's legacy profiler can die while it writes the trace (seen here): read the
    # events it wrote, and say so.
    raw = json.loads(text.rstrip(",") + "]")
    print("note: the trace was cut off; the events it holds are summed")
events = raw["traceEvents"] if isinstance(raw, dict) else raw
spans = collections.defaultdict(list)
for e in events:
    if e.get("ph") == "X" and "dur" in e:
        spans[e.get("tid")].append((float(e["ts"]), float(e["dur"]), e["name"]))
self_us = collections.Counter(); calls = collections.Counter(); total = 0.0
for tid, ev in spans.items():
    ev.sort(key=lambda x: (x[0], -x[1]))
    stack = []  # [end, name, child time]
    def close(upto):
        while stack and stack[-1][0] <= upto:
            end, name, child, dur = stack.pop()
            self_us[name] += dur - child
            if stack: stack[-1][2] += dur
    for ts, dur, name in ev:
        close(ts)
        if not stack: total += dur
        stack.append([ts + dur, name, 0.0, dur])
        calls[name] += 1
    close(float("inf"))
print(f"{a.trace}: {total / 1e3:.1f} ms in top-level ops")
print("| op | self ms | share | calls |\n|---|---|---|---|")
for name, us in self_us.most_common(a.top):
    print(f"| {name} | {us / 1e3:.1f} | {100 * us / max(total, 1e-9):.1f} % | {calls[name]} |")

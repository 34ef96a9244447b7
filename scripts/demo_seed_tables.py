#!/usr/bin/env python3
"""Markdown tables (mean ± std and per seed) from the results.json of several `limoe_train demo` runs.

usage: demo_seed_tables.py DEMO_OUT [DEMO_OUT ...]   (each the --out folder of one seed)
Prints the Table 1 ordering at the demo's label fraction, the stage-1 linear-probing gains per net,
and the per-net mIoU inside the SMS mixture; docs/results.md quotes its output.
"""
import json
import os
import statistics
import sys


def mean_std(values):
    if len(values) > 1:
        return f"{statistics.mean(values):.2f} ± {statistics.stdev(values):.2f}"
    return f"{values[0]:.2f}"


def main(folders):
    runs = []
    for folder in folders:
        path = os.path.join(folder, "results.json")
        try:
            with open(path) as f:
                runs.append(json.load(f))
        except (OSError, ValueError) as e:
            sys.exit(f"{path}: cannot read the demo results ({e})")
    seeds = ", ".join(str(r["seed"]) for r in runs)
    probe = lambda r, net, k: r["lp"][net][k]["miou"]
    print(f"| method | LP | {runs[0]['percent']:g} % | per seed ({seeds}) |\n|---|---|---|---|")
    for name, key in [("Random", "random"), ("single view (stage 1)", "stage1"), ("+ CML", "cml")]:
        lp = [probe(r, "minkunet34", key) for r in runs]
        ft = [r["finetune"][key]["miou"] for r in runs]
        print(f"| {name} | {mean_std(lp)} | {mean_std(ft)} | {', '.join(f'{x:.2f}' for x in ft)} |")
    sms = [r["sms"]["miou"] for r in runs]
    print(f"| + CML + SMS | – | {mean_std(sms)} | {', '.join(f'{x:.2f}' for x in sms)} |\n")
    print("| net (tiny) | random init | stage 1 | gain | per seed (random → stage 1) |\n|---|---|---|---|---|")
    for net, label in [("minkunet34", "MinkUNet-34"), ("spvcnn34", "SPVCNN"), ("frnet", "FRNet")]:
        a = [probe(r, net, "random") for r in runs]
        b = [probe(r, net, "stage1") for r in runs]
        pairs = "; ".join(f"{x:.2f} → {y:.2f}" for x, y in zip(a, b))
        print(f"| {label} | {mean_std(a)} | {mean_std(b)} | {mean_std([y - x for x, y in zip(a, b)])} | {pairs} |")
    inside = "; ".join(" / ".join(f"{r['sms']['nets'][v]['miou']:.2f}" for v in ("range", "voxel", "point")) for r in runs)
    print(f"\nSMS: each net's own mIoU inside the mixture (range / voxel / point), per seed: {inside}.")
    print("Wall time per seed: " + ", ".join(f"{r['wall_seconds']:.0f} s" for r in runs) + ".")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])

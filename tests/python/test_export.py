"""Loads the exported LiMoE models from Python (Debian python3-torch) and checks their logits
against the native C++ models' reference logits (tests/export/write_fixture.cc).

usage: /usr/bin/python3 test_export.py <liblimoe_ops.so> <fixture_dir>
"""
import json
import os
import subprocess
import sys

import torch

TOL = 1e-4


def main():
    lib, fixture = sys.argv[1], sys.argv[2]
    failures = []

    # Without the ops library the file cannot load: the error names the missing op. Checked in a
    # child process, because a loaded library cannot be unloaded.
    probe = subprocess.run(
        [sys.executable, "-c", "import torch, sys; torch.jit.load(sys.argv[1])", os.path.join(fixture, "sms.pt")],
        capture_output=True, text=True)
    if probe.returncode == 0 or "limoe::" not in probe.stderr:
        failures.append("loading without liblimoe_ops should fail naming a limoe op; got rc=%d %s"
                        % (probe.returncode, probe.stderr[-300:]))

    torch.ops.load_library(lib)
    ref = torch.load(os.path.join(fixture, "reference.pt"))
    scans = sorted(int(k.split("_")[1]) for k in ref if k.startswith("points_"))
    if len(scans) < 2:
        failures.append("reference.pt holds %d scans" % len(scans))
    for model in ("sms", "single"):
        extra = {"limoe_metadata.json": ""}
        m = torch.jit.load(os.path.join(fixture, model + ".pt"), _extra_files=extra)
        m.eval()
        meta = json.loads(extra["limoe_metadata.json"])
        if meta["num_classes"] != m.num_classes or len(m.class_names) != m.num_classes:
            failures.append("%s: metadata and attributes disagree" % model)
        if json.loads(m.limoe_metadata) != meta:
            failures.append("%s: attribute limoe_metadata differs from the extra file" % model)
        with torch.no_grad():
            for i in scans:
                pts = ref["points_%d" % i]
                want = ref["%s_%d" % (model, i)]
                got = m(pts)
                if got.shape != want.shape or got.dtype != torch.float32:
                    failures.append("%s scan %d: shape %s dtype %s, want %s" % (model, i, tuple(got.shape), got.dtype,
                                                                              tuple(want.shape)))
                    continue
                diff = (got - want).abs().max().item()
                print("%s scan %d: N=%d max|diff|=%.3g" % (model, i, pts.shape[0], diff))
                if not diff <= TOL:
                    failures.append("%s scan %d: max |diff| %.3g > %g" % (model, i, diff, TOL))
        # A bad input raises a clear error instead of crashing.
        try:
            m(torch.zeros(3, 3))
            failures.append("%s: [3, 3] input did not raise" % model)
        except Exception as e:  # torch.jit.Error
            if "[N, 4]" not in str(e):
                failures.append("%s: error for a [3, 3] input does not name the shape: %s" % (model, e))
    if failures:
        print("\n".join("FAIL: " + f for f in failures))
        return 1
    print("python export consumer: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())

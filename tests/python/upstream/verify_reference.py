"""Re-check a make_reference output dir from its files alone.

Why: proves that DIR/upstream.pth by itself determines DIR/logits.bin (no state hidden in the
generating process, e.g. calibration hooks), that its keys/shapes/order equal meta.json and the
reference module, and that the LiMoE stage-1 file holds the same backbone tensors.

  cd tests/python && /usr/bin/python3 -m upstream.verify_reference DIR [DIR ...]
"""
import json
import os
import sys
import time

import numpy as np
import torch

from . import checkpoints, frnet, limoe_stage1
from .make_reference import NETS


def verify(d: str) -> list:
    errs = []
    meta = json.load(open(os.path.join(d, "meta.json")))
    checkpoints.install_mmengine_stub()               # the pickle references mmengine classes
    ck = torch.load(os.path.join(d, "upstream.pth"))
    for k in ("meta", "state_dict", "message_hub", "optimizer", "param_schedulers"):
        if k not in ck:
            errs.append(f"checkpoint lacks '{k}'")
    sd = ck["state_dict"]
    if [[k, list(v.shape)] for k, v in sd.items()] != [[k, s] for k, s, _ in meta["state_dict"]]:
        errs.append("state_dict keys/shapes/order differ from meta.json")
    if meta.get("ddp_prefix"):
        sd = type(sd)((k[len("module."):], v) for k, v in sd.items())
    model = NETS[meta["net"]].build(meta["dataset"])
    if list(model.state_dict()) != list(sd):
        errs.append("reference module key order differs from the checkpoint")
    model.load_state_dict(sd, strict=True)
    pts = torch.from_numpy(np.fromfile(os.path.join(d, "points.bin"), dtype=np.float32).reshape(-1, 4))
    ref = torch.from_numpy(np.fromfile(os.path.join(d, "logits.bin"), dtype=np.float32)).reshape(meta["logits_shape"])
    t = time.time()
    if meta["net"] == "frnet":
        out = frnet.forward_points(model, pts, None, meta["preprocessing"].get("tie_break", "numpy"))
    else:
        out = NETS[meta["net"]].forward_points(model, pts)
    dt = time.time() - t
    if not torch.equal(out, ref):
        errs.append(f"logits differ after reloading: max {float((out - ref).abs().max()):.3g}")
    if "limoe_stage1_checkpoint" in meta:
        st1 = torch.load(os.path.join(d, meta["limoe_stage1_checkpoint"]))["state_dict"]
        ren = limoe_stage1.rename_backbone(sd)
        if list(st1)[0] != "head_2d.head.0.weight" or list(st1)[-1] != "head_3d.conv_seg.bias" or \
                any(not torch.equal(st1[k], v) for k, v in ren.items()):
            errs.append("LiMoE stage-1 tensors differ from the mmdet3d backbone")
    print(f"{d}: {'OK' if not errs else 'FAIL'} ({len(sd)} keys, forward {dt:.1f} s)")
    for e in errs:
        print("  -", e)
    return errs


def main(argv=None):
    dirs = (argv if argv is not None else sys.argv[1:])
    bad = sum(len(verify(d)) > 0 for d in dirs)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

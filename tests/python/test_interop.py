"""Upstream checkpoints in and out (limoe_train convert), against the independent PyTorch
reference of tests/python/upstream/ (mmdet3d MinkUNet-34 / SPVCNN-34 with torchsparse v1.4 rules,
the official FRNet with its RangeInterpolation, LiMoE stage-1 names).

For each format: the reference builds a seeded, BN-calibrated net, saves it the way mmengine does
(meta with numpy values, message_hub with HistoryBuffer instances, optimizer, schedulers) and
computes its logits on a real scan. Then, with our tool only:
  convert --from FORMAT -> export -> torch.jit.load -> forward(points)
must give the reference logits within 1e-4 * max(1, max |logit|) with >= 99.9 % argmax agreement,
and convert --to FORMAT must give back the identical state dict (keys, order, dtypes, values).

Usage: test_interop.py LIMOE_TRAIN LIBLIMOE_OPS FIXTURES_DIR WORK_DIR [--full] [--only NAME] [--reuse DIR]
Without --full the scans are cropped (|x|, |y| < 12 m, CI-sized); --full uses whole scans and
prints the figures docs/interop.md records. Exit 77 = the fixtures folder is absent (skipped).
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from upstream import checkpoints, make_reference  # noqa: E402

checkpoints.install_mmengine_stub()  # torch.load of an mmengine file needs its classes

KITTI = "squeezesegv3/sample_data/sequences/00/velodyne/000000.bin"
NUSC = "mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin"

CASES = [  # (name, reference net, dataset, our format, scan)
    ("minkunet34-kitti", "mmdet3d-minkunet34", "semantickitti", "mmdet3d-minkunet34", KITTI),
    ("spvcnn34-kitti", "mmdet3d-spvcnn34", "semantickitti", "mmdet3d-spvcnn34", KITTI),
    ("frnet-kitti", "frnet", "semantickitti", "frnet", KITTI),
    ("minkunet34-nuscenes", "mmdet3d-minkunet34", "nuscenes", "mmdet3d-minkunet34", NUSC),
    ("frnet-nuscenes", "frnet", "nuscenes", "frnet", NUSC),
]


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r.stdout


def crop(src, dst, dim, half):
    raw = np.fromfile(src, dtype=np.float32).reshape(-1, dim)
    keep = (np.abs(raw[:, 0]) < half) & (np.abs(raw[:, 1]) < half)
    raw[keep].tofile(dst)
    return int(keep.sum())


def same_state(a, b):
    """Keys, order, dtypes, shapes and values equal; returns the first difference or None."""
    ka, kb = list(a.keys()), list(b.keys())
    if ka != kb:
        for i, (x, y) in enumerate(zip(ka, kb)):
            if x != y:
                return f"key {i}: {x} vs {y}"
        return f"{len(ka)} vs {len(kb)} keys"
    for k in ka:
        if a[k].dtype != b[k].dtype or a[k].shape != b[k].shape or not torch.equal(a[k], b[k]):
            return f"{k}: {a[k].dtype} {tuple(a[k].shape)} vs {b[k].dtype} {tuple(b[k].shape)}"
    return None


def check_case(tool, work, fixtures, name, net, dataset, fmt, scan, full, ddp=False, reuse=None):
    d = os.path.join(work, name)
    os.makedirs(d, exist_ok=True)
    if reuse:  # reference outputs made earlier by upstream.make_reference (e.g. on whole scans)
        d = os.path.join(reuse, f"{net}_{dataset}")
        ddp = False
    src = os.path.join(fixtures, scan)
    dim = 5 if src.endswith(".pcd.bin") else 4
    if not full:
        scan_path = os.path.join(d, "scan" + (".pcd.bin" if dim == 5 else ".bin"))
        crop(src, scan_path, dim, 12.0)
    else:
        scan_path = src
    args = ["--net", net, "--dataset", dataset, "--seed", "0", "--scan", scan_path, "--out", d]
    if ddp:
        args.append("--ddp-prefix")
    t0 = time.time()
    if not reuse:
        make_reference.main(args)
    t_ref = time.time() - t0
    meta = json.load(open(os.path.join(d, "meta.json")))
    n, c = meta["logits_shape"]
    points = torch.from_numpy(np.fromfile(os.path.join(d, "points.bin"), dtype=np.float32).reshape(n, 4))
    ref = torch.from_numpy(np.fromfile(os.path.join(d, "logits.bin"), dtype=np.float32).reshape(n, c))

    ckpt, model, back = (os.path.join(d, x) for x in ("converted.ckpt", "model.pt", "back.pth"))
    for f in (ckpt, model, back):
        if os.path.exists(f):
            os.remove(f)
    run([tool, "convert", "--from", fmt, "--input", os.path.join(d, "upstream.pth"), "--out", ckpt])
    run([tool, "export", "--checkpoint", ckpt, "--out", model])
    m = torch.jit.load(model)
    t0 = time.time()
    with torch.no_grad():
        ours = m(points)
    t_ours = time.time() - t0
    assert ours.shape == ref.shape, f"{name}: logits {tuple(ours.shape)} vs reference {tuple(ref.shape)}"
    err = float((ours - ref).abs().max())
    tol = 1e-4 * max(1.0, float(ref.abs().max()))
    agree = float((ours.argmax(1) == ref.argmax(1)).double().mean())
    bad = int(((ours - ref).abs() > tol).any(1).sum())

    run([tool, "convert", "--to", fmt, "--input", ckpt, "--out", back])
    original = torch.load(os.path.join(d, "upstream.pth"), map_location="cpu")["state_dict"]
    returned = torch.load(back, map_location="cpu")["state_dict"]
    if ddp:
        original = type(original)((k[len("module."):], v) for k, v in original.items())
    diff = same_state(original, returned)
    print(f"{name}: {n} points, {c} rows, max |ours - ref| {err:.3g} (tol {tol:.3g}, {bad} points over), "
          f"argmax agreement {100 * agree:.3f} %, round trip {'identical' if diff is None else diff}; "
          f"reference {t_ref:.1f} s, export forward {t_ours:.2f} s; {meta.get('preprocessing', {})}")
    ok = err <= tol and agree >= 0.999 and diff is None
    return ok, meta


def check_stage1(tool, work, meta_dir):
    """limoe-slidr: the reference's stage-1 file in, ours out, identical back."""
    src = os.path.join(meta_dir, "limoe_stage1.pth")
    ckpt, back = os.path.join(meta_dir, "stage1.ckpt"), os.path.join(meta_dir, "stage1_back.pth")
    for f in (ckpt, back):
        if os.path.exists(f):
            os.remove(f)
    run([tool, "convert", "--from", "limoe-slidr", "--input", src, "--out", ckpt])
    run([tool, "convert", "--to", "limoe-slidr", "--input", ckpt, "--out", back])
    # The frozen 2D side of a stage-1 file (backbone_2d, head_2d: the image encoder) is not part of
    # the LiDAR net and is not kept; everything else comes back in the file's order.
    original = torch.load(src, map_location="cpu")["state_dict"]
    original = type(original)((k, v) for k, v in original.items() if not k.startswith(("backbone_2d.", "head_2d.")))
    diff = same_state(original, torch.load(back, map_location="cpu")["state_dict"])
    print(f"limoe-slidr: {len(original)} tensors, round trip {'identical' if diff is None else diff}")
    return diff is None


def check_finetune_from_converted(tool, work, ckpt, source_dir):
    """A converted upstream segmentor is a starting point: finetune with init_from on it runs."""
    d = os.path.join(work, "finetune_from_converted")
    data = os.path.join(d, "data")
    if not os.path.isdir(data):
        run([tool, "generate", "--out", data, "--scans", "2", "--seed", "3"])
    cfg = {
        "_base_": [os.path.join(source_dir, "configs/_base_/models/upstream/mmdet3d-minkunet34_semantickitti.json"),
                   os.path.join(source_dir, "configs/_base_/schedules/tiny-synthetic.json")],
        "model": {"head": "linear"},
        "data": {"train": {"root": data, "cameras": ["none"], "load_images": False}},
        "train": {"epochs": 1, "batch_size": 1, "num_workers": 0},
        "init_from": {"path": ckpt, "map": {"backbone.head.": None, "backbone.": "backbone."}, "allow_missing": ["head."]},
    }
    path = os.path.join(d, "finetune.json")
    with open(path, "w") as f:
        json.dump(cfg, f)
    out = run([tool, "finetune", "--config", path, "--work-dir", os.path.join(d, "run"), "--quiet"])
    ok = os.path.exists(os.path.join(d, "run", "checkpoints", "last.ckpt"))
    print(f"finetune from a converted checkpoint: {'ran' if ok else 'NO CHECKPOINT'}")
    return ok


def check_eval_infer(tool, work, fixtures, ckpt, scan_dir):
    """eval and infer take a converted checkpoint like any segmentor of ours."""
    d = os.path.join(work, "eval_infer")
    if os.path.isdir(d):
        import shutil
        shutil.rmtree(d)
    os.makedirs(d)
    scan = os.path.join(scan_dir, "scan.bin")  # the cropped KITTI scan check_case wrote
    run([tool, "infer", "--checkpoint", ckpt, "--input", scan, "--out", os.path.join(d, "infer")])
    labels = [f for f in os.listdir(os.path.join(d, "infer")) if f.endswith(".label")]
    n = os.path.getsize(scan) // 16
    ok = len(labels) == 1 and os.path.getsize(os.path.join(d, "infer", labels[0])) == 4 * n
    out = run([tool, "eval", "--checkpoint", ckpt, "--data", os.path.join(fixtures, "squeezesegv3/sample_data"),
               "--label-dir", "velodyne", "--max-scans", "1", "--quiet", "--out", os.path.join(d, "eval.json")])
    miou = json.load(open(os.path.join(d, "eval.json"))).get("miou")
    ok = ok and miou is not None
    print(f"infer and eval of a converted checkpoint: {'ran' if ok else 'FAILED'} (mIoU of the random-weight net {miou})")
    return ok


def check_wrong_files(tool, work, refs):
    """Another net's file, or a wrong dataset: one error naming the file and the key; nothing written."""
    ok = True
    cases = [("mmdet3d-minkunet34", refs["spvcnn34-kitti"], "point_transforms"),
             ("mmdet3d-spvcnn34", refs["minkunet34-kitti"], "point_transforms"),
             ("mmdet3d-minkunet34", refs["frnet-kitti"], "decode_head.conv_seg.weight"),
             ("frnet", refs["minkunet34-kitti"], "decode_head.conv_seg.weight")]
    for fmt, ref_dir, text in cases:
        out = os.path.join(work, "wrong.ckpt")
        r = subprocess.run([tool, "convert", "--from", fmt, "--input", os.path.join(ref_dir, "upstream.pth"), "--out", out],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        msg = r.stderr + r.stdout
        good = r.returncode != 0 and text in msg and "upstream.pth" in msg and not os.path.exists(out) and "frame #" not in msg
        print(f"wrong file as {fmt}: {'clear error' if good else 'BAD'}: {msg.strip().splitlines()[-1] if msg.strip() else ''}")
        ok = ok and good
    return ok


def main():
    tool, ops, fixtures, work = sys.argv[1:5]
    full = "--full" in sys.argv
    only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None
    reuse = sys.argv[sys.argv.index("--reuse") + 1] if "--reuse" in sys.argv else None
    if not os.path.isdir(fixtures):
        print(f"SKIPPED: the real sample scans are not at {fixtures} (set LIMOE_FIXTURES_DIR; docs/fixtures.md)")
        return 77
    torch.ops.load_library(ops)
    os.makedirs(work, exist_ok=True)
    failures = []
    refs = {}
    for i, (name, net, dataset, fmt, scan) in enumerate(CASES):
        if only and only != name:
            continue
        refs[name] = os.path.join(reuse, f"{net}_{dataset}") if reuse else os.path.join(work, name)
        ok, _ = check_case(tool, work, fixtures, name, net, dataset, fmt, scan, full, ddp=(i == 0), reuse=reuse)
        if not ok:
            failures.append(name)
        ref_dir = os.path.join(reuse, f"{net}_{dataset}") if reuse else os.path.join(work, name)
        if net == "mmdet3d-minkunet34" and dataset == "semantickitti" and not check_stage1(tool, work, ref_dir):
            failures.append("limoe-slidr")
    source_dir = os.path.dirname(os.path.dirname(HERE))
    if "minkunet34-kitti" in refs:
        sys.path.insert(0, os.path.join(source_dir, "scripts"))
        import limoe_checkpoint  # the documented Python reader of our format
        ckpt = os.path.join(work, "minkunet34-kitti", "converted.ckpt") if not reuse else os.path.join(refs["minkunet34-kitti"], "converted.ckpt")
        ours = limoe_checkpoint.read(ckpt)
        up = torch.load(os.path.join(refs["minkunet34-kitti"], "upstream.pth"), map_location="cpu")["state_dict"]
        up = {k[len("module."):] if k.startswith("module.") else k: v for k, v in up.items()}
        same = torch.equal(ours["model"]["backbone.head.weight"], up["decode_head.conv_seg.weight"]) and \
            ours["extra"]["stage"] == "convert"
        print(f"scripts/limoe_checkpoint.py reads the converted checkpoint: {'yes' if same else 'NO'}")
        if not same:
            failures.append("python reader")
        if not check_finetune_from_converted(tool, work, ckpt, source_dir):
            failures.append("finetune from converted")
        if not reuse and not check_eval_infer(tool, work, fixtures, ckpt, refs["minkunet34-kitti"]):
            failures.append("eval/infer of converted")
    if all(k in refs for k in ("minkunet34-kitti", "spvcnn34-kitti", "frnet-kitti")) and not check_wrong_files(tool, work, refs):
        failures.append("wrong files")
    if failures:
        print("FAILED:", ", ".join(failures))
        return 1
    print("all interop checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())

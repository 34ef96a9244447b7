"""CLI: write an upstream-style checkpoint plus the logits the upstream net computes for one scan.

Why: the C++ importer test loads DIR/upstream.pth into our C++ net, runs DIR/points.bin and
compares with DIR/logits.bin. Everything is seeded; the weights are random but calibrated
(weights.py), the checkpoint is mmengine-shaped (checkpoints.py).

  cd tests/python && /usr/bin/python3 -m upstream.make_reference --net mmdet3d-minkunet34 \
      --dataset semantickitti --seed 0 --scan .../velodyne/000000.bin --out work_dirs/ref_mink

Outputs: upstream.pth; points.bin (float32 [N, 4] x, y, z, intensity: the exact network input);
logits.bin (float32 [N, C], row-major, no header); backbone_feats.bin (float32 [N, 96], voxel nets
only: per-point backbone output, for checking a backbone-only import such as LiMoE stage 1);
limoe_stage1.pth (voxel nets only, mmengine-shaped too: random head_2d 768 -> 64, the same
backbone tensors under LiMoE stage-1 names, random head_3d 96 -> 64); meta.json (shapes, classes, the ordered key list with shapes, timing,
preprocessing diagnostics).
"""
import argparse
import json
import os
import time
from collections import OrderedDict

import numpy as np
import torch

from . import checkpoints, frnet, limoe_stage1, mmdet3d_minkunet, mmdet3d_spvcnn, weights

NETS = {"mmdet3d-minkunet34": mmdet3d_minkunet, "mmdet3d-spvcnn34": mmdet3d_spvcnn, "frnet": frnet}

CFG_TEXT = {
    "mmdet3d-minkunet34": """model = dict(
    type='MinkUNet',
    data_preprocessor=dict(type='Det3DDataPreprocessor', voxel=True, voxel_type='minkunet',
        batch_first=False, max_voxels=None, voxel_layer=dict(max_num_points=-1,
        point_cloud_range=[-100, -100, -20, 100, 100, 20], voxel_size=[0.05, 0.05, 0.05],
        max_voxels=(-1, -1))),
    backbone=dict(type='MinkUNetBackbone', in_channels=4, num_stages=4, base_channels=32,
        encoder_channels=[32, 64, 128, 256], encoder_blocks=[2, 3, 4, 6],
        decoder_channels=[256, 128, 96, 96], decoder_blocks=[2, 2, 2, 2], block_type='basic',
        sparseconv_backend='torchsparse'),
    decode_head=dict(type='MinkUNetHead', channels=96, num_classes={C}, dropout_ratio=0,
        loss_decode=dict(type='mmdet.CrossEntropyLoss', avg_non_ignore=True), ignore_index={I}),
    train_cfg=dict(), test_cfg=dict())
optim_wrapper = dict(type='OptimWrapper', optimizer=dict(type='AdamW', lr=0.008, weight_decay=0.01),
    clip_grad=dict(max_norm=10, norm_type=2))
param_scheduler = [dict(type='MultiStepLR', begin=0, end=36, by_epoch=True, milestones=[24, 32], gamma=0.1)]
default_scope = 'mmdet3d'
""",
    "frnet": """model = dict(
    type='FRNet',
    data_preprocessor=dict(type='FrustumRangePreprocessor', H={H}, W={W}, fov_up={FU}, fov_down={FD},
        ignore_index={I}),
    voxel_encoder=dict(type='FrustumFeatureEncoder', in_channels=4, feat_channels=(64, 128, 256, 256),
        with_distance=True, with_cluster_center=True, norm_cfg=dict(type='SyncBN', eps=1e-3,
        momentum=0.01), with_pre_norm=True, feat_compression=16),
    backbone=dict(type='FRNetBackbone', in_channels=16, point_in_channels=384, output_shape=({H}, {W}),
        depth=34, stem_channels=128, num_stages=4, out_channels=(128, 128, 128, 128),
        strides=(1, 2, 2, 2), dilations=(1, 1, 1, 1), fuse_channels=(256, 128),
        norm_cfg=dict(type='SyncBN', eps=1e-3, momentum=0.01),
        point_norm_cfg=dict(type='SyncBN', eps=1e-3, momentum=0.01), act_cfg=dict(type='HSwish', inplace=True)),
    decode_head=dict(type='FRHead', in_channels=128, middle_channels=(128, 256, 128, 64),
        norm_cfg=dict(type='SyncBN', eps=1e-3, momentum=0.01), channels=64, dropout_ratio=0,
        num_classes={C}, ignore_index={I}, conv_seg_kernel_size=1),
    auxiliary_head=[dict(type='FrustumHead', channels=128, num_classes={C}, dropout_ratio=0,
        conv_seg_kernel_size=1, ignore_index={I}, indices=i) for i in (0, 2, 3, 4)])
test_pipeline = [dict(type='LoadPointsFromFile', coord_type='LIDAR', load_dim={LD}, use_dim=4),
    dict(type='RangeInterpolation', H={H}, W={IW}, fov_up={FU}, fov_down={FD}, ignore_index={I}),
    dict(type='Pack3DDetInputs', keys=['points'], meta_keys=['num_points'])]
optim_wrapper = dict(type='{OW}', optimizer=dict(type='AdamW', lr=0.01, betas=(0.9, 0.999),
    weight_decay=0.01, eps=1e-06))
param_scheduler = [dict(type='OneCycleLR', total_steps={T}, by_epoch=False, eta_max=0.01,
    pct_start=0.2, div_factor=25.0, final_div_factor=100.0)]
""",
}
CFG_TEXT["mmdet3d-spvcnn34"] = CFG_TEXT["mmdet3d-minkunet34"].replace(
    "type='MinkUNetBackbone'", "type='SPVCNNBackbone'").replace(
    "sparseconv_backend='torchsparse')", "sparseconv_backend='torchsparse', drop_ratio=0.3)")


def load_scan(path: str, load_dim: int = 0) -> torch.Tensor:
    raw = np.fromfile(path, dtype=np.float32)
    dim = load_dim or (5 if path.endswith(".pcd.bin") else 4)
    if raw.size % dim:
        raise ValueError(f"{path}: {raw.size} floats is not a multiple of {dim}")
    return torch.from_numpy(np.ascontiguousarray(raw.reshape(-1, dim)[:, :4]))


def key_list(state_dict) -> list:
    return [[k, list(v.shape), str(v.dtype).replace("torch.", "")] for k, v in state_dict.items()]


def build_model(net: str, dataset: str, seed: int, points: torch.Tensor):
    mod = NETS[net]
    torch.manual_seed(seed)
    model = mod.build(dataset)
    weights.randomize_(model, seed)
    g = torch.Generator().manual_seed(seed + 1)
    calib = points[torch.rand(points.shape[0], generator=g) < 0.5]   # a different cloud than the test
    weights.calibrate_bn_(model, mod.forward_points, calib, seed)
    model.eval()
    return mod, model


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--net", required=True, choices=sorted(NETS))
    ap.add_argument("--dataset", required=True, choices=["semantickitti", "nuscenes"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scan", required=True, help=".bin (float32 x4) or .pcd.bin (float32 x5)")
    ap.add_argument("--load-dim", type=int, default=0, help="floats per point (default from the name)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--tie-break", default="numpy", choices=["numpy", "stable"],
                    help="FRNet RangeInterpolation owner of equal-depth points (see frnet.py)")
    ap.add_argument("--ddp-prefix", action="store_true", help="store keys as 'module.<key>'")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)

    points = load_scan(a.scan, a.load_dim)
    t0 = time.time()
    mod, model = build_model(a.net, a.dataset, a.seed, points)
    t_build = time.time() - t0

    info = {}
    t0 = time.time()
    if a.net == "frnet":
        logits = frnet.forward_points(model, points, info, a.tie_break)
        backbone_feats = None
    else:
        with torch.no_grad():
            feats, coords, p2v = mmdet3d_minkunet.voxelize_minkunet(points)
            vfeat = model.backbone(feats, coords)
            logits = model.decode_head(vfeat)[p2v]
            backbone_feats = vfeat[p2v]
        info = {"num_voxels": int(feats.shape[0]), "voxel_size": mmdet3d_minkunet.VOXEL_SIZE}
    t_fwd = time.time() - t0

    num_classes = logits.shape[1]
    if a.net == "frnet":
        c = frnet.CONFIGS[a.dataset]
        cfg = CFG_TEXT["frnet"].format(H=c["H"], W=c["W"], FU=c["fov_up"], FD=c["fov_down"], I=c["ignore_index"],
                                       C=c["num_classes"], IW=c["interp_W"], LD=5 if a.dataset == "nuscenes" else 4,
                                       OW="AmpOptimWrapper" if a.dataset == "semantickitti" else "OptimWrapper",
                                       T=50000 if a.dataset == "semantickitti" else 150000)
        sched, it, epoch = "onecycle", (50000 if a.dataset == "semantickitti" else 150000), 0
        amp = a.dataset == "semantickitti"
        versions = ("0.9.0", "1.3.0")
    else:
        ignore = 19 if a.dataset == "semantickitti" else 16
        cfg = CFG_TEXT[a.net].format(C=num_classes, I=ignore)
        sched, it, epoch, amp, versions = "multistep", 36 * 9565, 36, False, ("0.7.3", "1.4.0")
    meta_ds = checkpoints.dataset_meta(a.dataset)
    stored = checkpoints.save_like_mmengine(
        os.path.join(a.out, "upstream.pth"), model, meta_ds, cfg,
        experiment_name=f"{a.net}_{a.dataset}_seed{a.seed}", seed=a.seed, epoch=epoch, it=it,
        schedule=sched, amp=amp, mmengine_version=versions[0], mmdet3d_version=versions[1],
        ddp_prefix=a.ddp_prefix)

    points.numpy().astype(np.float32).tofile(os.path.join(a.out, "points.bin"))
    logits.numpy().astype(np.float32).tofile(os.path.join(a.out, "logits.bin"))
    out_meta = OrderedDict(
        net=a.net, dataset=a.dataset, seed=a.seed, scan=os.path.abspath(a.scan),
        points_file="points.bin", points_shape=list(points.shape), logits_file="logits.bin",
        logits_shape=list(logits.shape), dtype="float32", layout="row-major, no header",
        num_classes=num_classes, classes=meta_ds["classes"],
        head_rows_note=("FRNet head rows include the ignore class (last row)" if a.net == "frnet"
                        else "mmdet3d MinkUNetHead rows exclude the ignore class"),
        ddp_prefix=a.ddp_prefix, checkpoint="upstream.pth",
        num_parameters=int(sum(p.numel() for p in model.parameters())),
        forward_seconds=round(t_fwd, 2), build_and_calibrate_seconds=round(t_build, 2),
        torch_version=torch.__version__, torch_threads=torch.get_num_threads(),
        preprocessing=info,
        logits_stats=dict(mean=float(logits.mean()), std=float(logits.std()),
                          argmax_histogram=torch.bincount(logits.argmax(1), minlength=num_classes).tolist()),
        state_dict=key_list(stored))
    if backbone_feats is not None:
        backbone_feats.numpy().astype(np.float32).tofile(os.path.join(a.out, "backbone_feats.bin"))
        out_meta["backbone_feats_file"] = "backbone_feats.bin"
        out_meta["backbone_feats_shape"] = list(backbone_feats.shape)
        g = torch.Generator().manual_seed(a.seed + 3)
        head = (torch.randn(64, 96, generator=g) * 0.1, torch.randn(64, generator=g) * 0.01)
        head2d = (torch.randn(64, 768, 1, 1, generator=g) * 0.05, torch.randn(64, generator=g) * 0.01)
        st1 = limoe_stage1.stage1_state_dict(model.state_dict(), head, head2d)
        checkpoints.save_like_mmengine(
            os.path.join(a.out, "limoe_stage1.pth"), model, checkpoints.dataset_meta("nuscenes"),
            "model = dict(type='SLidR', backbone_3d=dict(type='%s'), head_3d=dict(type='LinearHead', "
            "channels=96, num_classes=64))" % ("MinkUNetBackbone" if "minkunet" in a.net else "SPVCNNBackbone"),
            experiment_name=f"slidr_{a.net}_seed{a.seed}", seed=a.seed, epoch=100, it=100 * 7033,
            schedule="onecycle", mmengine_version="0.8.4", mmdet3d_version="1.2.0", extra_state=st1)
        out_meta["limoe_stage1_checkpoint"] = "limoe_stage1.pth"
        out_meta["limoe_stage1_state_dict"] = key_list(st1)
    with open(os.path.join(a.out, "meta.json"), "w") as f:
        json.dump(out_meta, f, indent=1)
    print(f"{a.net} {a.dataset}: {points.shape[0]} points -> logits {list(logits.shape)}, "
          f"forward {t_fwd:.1f} s (build+calibrate {t_build:.1f} s); argmax classes used: "
          f"{int((torch.bincount(logits.argmax(1), minlength=num_classes) > 0).sum())}/{num_classes}; "
          f"{info}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The official FRNet (Xiangxu-0103/FRNet, HEAD) in eval mode with its test-time preprocessing,
in plain PyTorch/numpy, with state_dict keys, order and shapes equal to FRNet's checkpoints.

Why: reference logits for the C++ FRNet after importing an official FRNet checkpoint. Read in
Xiangxu-0103/FRNet: configs/_base_/models/frnet.py, configs/frnet/frnet-{semantickitti,
nuscenes}_seg.py, configs/_base_/datasets/*_seg.py (test_pipeline), frnet/datasets/transforms/
transforms_3d.py (RangeInterpolation), frnet/models/data_preprocessors/data_preprocessor.py
(frustum_region_group), voxel_encoders/frustum_encoder.py, backbones/frnet_backbone.py,
decode_heads/frnet_head.py, decode_heads/frustum_head.py, segmentors/frnet.py; and mmcv's
build_norm_layer (SyncBN -> abbreviation "bn") and HSwish (= nn.Hardswish for torch >= 1.7).

Child order (state_dict order): FRNet.__init__ calls EncoderDecoder3D.__init__ first (backbone,
decode_head, auxiliary_head ModuleList) and only then builds voxel_encoder, so voxel_encoder.*
keys come LAST. Inside FRHead the Base3DDecodeHead part (conv_seg) is registered before mlps.
Inside FRNetBackbone: stem, point_stem, fusion_stem, point_fusion_layers, pixel_fusion_layers,
attention_layers (ModuleLists created before the stage loop), layer1..4, fuse_layer1,
point_fuse_layer1, fuse_layer2, point_fuse_layer2. Norms everywhere: eps 1e-3, momentum 0.01.
"""
from typing import Dict, Tuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

CONFIGS = {
    # grid, fov, RangeInterpolation grid, classes incl. the ignore row, ignore index
    "semantickitti": dict(H=64, W=512, fov_up=3.0, fov_down=-25.0, interp_W=2048, num_classes=20,
                          ignore_index=19),
    "nuscenes": dict(H=32, W=480, fov_up=10.0, fov_down=-30.0, interp_W=1920, num_classes=17,
                     ignore_index=16),
}
EPS, MOMENTUM = 1e-3, 0.01


def bn1d(c):
    return nn.BatchNorm1d(c, eps=EPS, momentum=MOMENTUM)


def bn2d(c):
    return nn.BatchNorm2d(c, eps=EPS, momentum=MOMENTUM)


def conv3x3(cin, cout, stride=1):
    return nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False)


# ------------------------------------------------------------------ test-time preprocessing

def range_interpolation(points: np.ndarray, H: int, W: int, fov_up: float, fov_down: float,
                        tie_break: str = "numpy") -> Tuple[np.ndarray, Dict]:
    """FRNet RangeInterpolation.transform at test time (no labels), float32 numpy like upstream.

    Every point is projected to the (H, W) grid; points are written far-to-near (argsort of depth,
    reversed), so the nearest point owns a pixel. Upstream then marks a pixel valid with
    `proj_idx > 0`, so the pixel owned by point index 0 counts as EMPTY (kept here on purpose).
    An empty pixel whose left and right neighbours (same row, no wrap-around) are valid gets a new
    point = float32 mean of the two owners' (x, y, z, i); new points are appended in row-major
    pixel order. The upstream loop updates the mask as it goes, but a pixel can only be filled when
    its right neighbour is valid, so that update never changes a later decision: the vectorised
    form below is equivalent.

    tie_break: upstream writes in `np.argsort(depth)[::-1]` order, numpy's default (unstable)
    sort, so which of two points at the SAME float32 depth owns a pixel depends on numpy's sort
    internals ("numpy", the default, reproduces that call on this numpy). "stable" makes it
    implementable elsewhere: among equal depths the lowest point index owns the pixel (what a
    stable ascending sort reversed gives). info["depth_ties"] lists every tied pixel either way."""
    pts = np.ascontiguousarray(points, dtype=np.float32)
    fov_up_r, fov_down_r = fov_up / 180.0 * np.pi, fov_down / 180.0 * np.pi
    fov = abs(fov_down_r) + abs(fov_up_r)
    depth = np.linalg.norm(pts[:, :3], 2, axis=1)
    yaw = -np.arctan2(pts[:, 1], pts[:, 0])
    pitch = np.arcsin(pts[:, 2] / depth)
    proj_x = 0.5 * (yaw / np.pi + 1.0)
    proj_y = 1.0 - (pitch + abs(fov_down_r)) / fov
    proj_x *= W
    proj_y *= H
    px = np.maximum(0, np.minimum(W - 1, np.floor(proj_x))).astype(np.int64)
    py = np.maximum(0, np.minimum(H - 1, np.floor(proj_y))).astype(np.int64)

    if tie_break == "numpy":
        order = np.argsort(depth)[::-1]                     # the same call as upstream
    elif tie_break == "stable":
        order = np.argsort(depth, kind="stable")[::-1]
    else:
        raise ValueError(tie_break)
    proj_idx = np.full((H, W), -1, dtype=np.int64)
    proj_image = np.full((H, W, pts.shape[1]), -1, dtype=np.float32)
    proj_idx[py[order], px[order]] = np.arange(depth.shape[0])[order]
    proj_image[py[order], px[order]] = pts[order]
    valid = proj_idx > 0                                    # upstream's off-by-one, kept

    fill = np.zeros((H, W), dtype=bool)
    fill[:, 1:-1] = ~valid[:, 1:-1] & valid[:, :-2] & valid[:, 2:]
    ys, xs = np.nonzero(fill)                               # row-major order
    new = ((proj_image[ys, xs - 1] + proj_image[ys, xs + 1]) / 2).astype(np.float32)
    out = np.concatenate([pts, new], axis=0) if len(new) else pts

    # Diagnostics for a second implementation: pixels whose owner is ambiguous (two or more points
    # at the same smallest depth with different values, or point 0 among them), and points whose
    # scaled coordinate lies within 1e-4 px of a pixel border (1-ulp trig differences can move them).
    key = py * W + px
    o = np.lexsort((depth, key))
    ks, ds = key[o], depth[o]
    first = np.r_[True, ks[1:] != ks[:-1]]
    start = np.maximum.accumulate(np.where(first, np.arange(len(o)), 0))
    tie = (~first) & (ds == ds[start])
    ambiguous, ties = 0, []
    for i in np.nonzero(tie)[0]:
        a, b = o[start[i]], o[i]
        if a == 0 or b == 0 or not np.array_equal(pts[a], pts[b]):
            ambiguous += 1
        r, c = int(py[a]), int(px[a])
        ties.append(dict(row=r, col=c, points=[int(a), int(b)], owner=int(proj_idx[r, c])))
    frac_x, frac_y = proj_x - np.floor(proj_x), proj_y - np.floor(proj_y)
    near = lambda f: (f < 1e-4) | (f > 1 - 1e-4)
    info = dict(num_points=int(pts.shape[0]), num_interpolated=int(len(new)),
                ambiguous_owner_pixels=int(ambiguous), depth_ties=ties, tie_break=tie_break,
                point0_pixel_treated_empty=bool(proj_idx[py[0], px[0]] == 0),
                interp_grid_border_points=int((near(frac_x) | near(frac_y)).sum()))
    return out, info


def frustum_coords(points: torch.Tensor, H: int, W: int, fov_up: float, fov_down: float,
                   batch: int = 0) -> torch.Tensor:
    """FrustumRangePreprocessor.frustum_region_group: [N, 3] int64 (batch, row, col), float32
    torch ops in upstream's order (floor, then clamp)."""
    fov_up_r, fov_down_r = fov_up / 180 * np.pi, fov_down / 180 * np.pi
    fov = abs(fov_down_r) + abs(fov_up_r)
    depth = torch.linalg.norm(points[:, :3], 2, dim=1)
    yaw = -torch.atan2(points[:, 1], points[:, 0])
    pitch = torch.arcsin(points[:, 2] / depth)
    cx = 0.5 * (yaw / np.pi + 1.0)
    cy = 1.0 - (pitch + abs(fov_down_r)) / fov
    cx = cx * W
    cy = cy * H
    cx = torch.clamp(torch.floor(cx), min=0, max=W - 1).long()
    cy = torch.clamp(torch.floor(cy), min=0, max=H - 1).long()
    return torch.stack([torch.full_like(cy, batch), cy, cx], dim=1)


def group(coors: torch.Tensor, H: int, W: int, stride: int = 1):
    """Unique (b, row//s, col//s) rows in sorted order + inverse map (torch.unique(dim=0) order)."""
    h, w = H // stride, W // stride
    key = (coors[:, 0] * h + coors[:, 1] // stride) * w + coors[:, 2] // stride
    uniq, inv = torch.unique(key, return_inverse=True)
    ucoors = torch.stack([uniq // (h * w), (uniq // w) % h, uniq % w], dim=1)
    return ucoors, inv


def scatter_max(src: torch.Tensor, index: torch.Tensor, n: int) -> torch.Tensor:
    out = src.new_zeros(n, src.shape[1])
    return out.scatter_reduce_(0, index.unsqueeze(1).expand_as(src), src, "amax", include_self=False)


def scatter_mean(src: torch.Tensor, index: torch.Tensor, n: int) -> torch.Tensor:
    out = src.new_zeros(n, src.shape[1]).index_add_(0, index, src)
    cnt = torch.bincount(index, minlength=n).clamp_(min=1).to(src.dtype)
    return out / cnt.unsqueeze(1)


# ------------------------------------------------------------------ modules

class FrustumFeatureEncoder(nn.Module):
    def __init__(self, in_channels=4, feat_channels=(64, 128, 256, 256), compression=16):
        super().__init__()
        c = [in_channels + 1 + 3] + list(feat_channels)      # + distance + cluster offset
        self.pre_norm = bn1d(c[0])
        layers = []
        for i in range(len(c) - 1):
            if i == len(c) - 2:
                layers.append(nn.Linear(c[i], c[i + 1]))
            else:
                layers.append(nn.Sequential(nn.Linear(c[i], c[i + 1], bias=False), bn1d(c[i + 1]),
                                            nn.ReLU(inplace=True)))
        self.ffe_layers = nn.ModuleList(layers)
        self.compression_layers = nn.Sequential(nn.Linear(c[-1], compression), nn.ReLU(inplace=True))

    def forward(self, d: dict) -> dict:
        feats, coors = d["voxels"], d["coors"]
        vcoors, inv = group(coors, d["H"], d["W"])
        n = vcoors.shape[0]
        dist = torch.norm(feats[:, :3], 2, 1, keepdim=True)
        mean = scatter_mean(feats, inv, n)[inv]
        x = torch.cat([feats, dist, feats[:, :3] - mean[:, :3]], dim=-1)
        x = self.pre_norm(x)
        point_feats = []
        for layer in self.ffe_layers:
            x = layer(x)
            point_feats.append(x)
        d["voxel_feats"] = self.compression_layers(scatter_max(x, inv, n))
        d["voxel_coors"] = vcoors
        d["point_feats"] = point_feats
        return d


class BasicBlock(nn.Module):
    def __init__(self, inplanes, planes, stride=1, downsample=None):
        super().__init__()
        self.conv1 = conv3x3(inplanes, planes, stride)
        self.bn1 = bn2d(planes)
        self.conv2 = conv3x3(planes, planes)
        self.bn2 = bn2d(planes)
        self.relu = nn.Hardswish(inplace=True)
        self.downsample = downsample

    def forward(self, x):
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        identity = self.downsample(x) if self.downsample is not None else x
        return self.relu(out + identity)


class ConvModule(nn.Module):
    """mmcv ConvModule(conv3x3 no bias, SyncBN 'bn', HSwish 'activate')."""

    def __init__(self, cin, cout):
        super().__init__()
        self.conv = conv3x3(cin, cout)
        self.bn = bn2d(cout)
        self.activate = nn.Hardswish(inplace=True)

    def forward(self, x):
        return self.activate(self.bn(self.conv(x)))


def point_layer(cin, cout):
    return nn.Sequential(nn.Linear(cin, cout, bias=False), bn1d(cout), nn.ReLU(inplace=True))


def fusion_layer(cin, cout):
    return nn.Sequential(conv3x3(cin, cout), bn2d(cout), nn.Hardswish(inplace=True))


def attention_layer(c):
    return nn.Sequential(conv3x3(c, c), bn2d(c), nn.Hardswish(inplace=True), conv3x3(c, c), bn2d(c),
                         nn.Sigmoid())


class FRNetBackbone(nn.Module):
    def __init__(self, H, W, in_channels=16, point_in_channels=384, stem=128,
                 blocks=(3, 4, 6, 3), out_channels=(128, 128, 128, 128), strides=(1, 2, 2, 2),
                 fuse_channels=(256, 128)):
        super().__init__()
        self.ny, self.nx = H, W
        self.stem = nn.Sequential(conv3x3(in_channels, stem // 2), bn2d(stem // 2), nn.Hardswish(True),
                                  conv3x3(stem // 2, stem), bn2d(stem), nn.Hardswish(True),
                                  conv3x3(stem, stem), bn2d(stem), nn.Hardswish(True))
        self.point_stem = point_layer(point_in_channels, stem)
        self.fusion_stem = fusion_layer(stem * 2, stem)
        self.point_fusion_layers = nn.ModuleList()
        self.pixel_fusion_layers = nn.ModuleList()
        self.attention_layers = nn.ModuleList()
        self.strides = []
        inplanes, overall = stem, 1
        for i, n in enumerate(blocks):
            overall *= strides[i]
            self.strides.append(overall)
            planes = out_channels[i]
            down = None
            if strides[i] != 1 or inplanes != planes:
                down = nn.Sequential(nn.Conv2d(inplanes, planes, 1, stride=strides[i], bias=False),
                                     bn2d(planes))
            layer = [BasicBlock(inplanes, planes, strides[i], down)]
            layer += [BasicBlock(planes, planes) for _ in range(1, n)]
            self.point_fusion_layers.append(point_layer(inplanes + planes, planes))
            self.pixel_fusion_layers.append(fusion_layer(planes * 2, planes))
            self.attention_layers.append(attention_layer(planes))
            inplanes = planes
            self.add_module(f"layer{i + 1}", nn.Sequential(*layer))
        cin = stem + sum(out_channels)
        for i, c in enumerate(fuse_channels):
            self.add_module(f"fuse_layer{i + 1}", ConvModule(cin, c))
            self.add_module(f"point_fuse_layer{i + 1}", point_layer(cin, c))
            cin = c
        self.num_fuse = len(fuse_channels)

    def frustum2pixel(self, feats, coors, batch_size, stride):
        img = feats.new_zeros(batch_size, self.ny // stride, self.nx // stride, feats.shape[-1])
        img[coors[:, 0], coors[:, 1], coors[:, 2]] = feats
        return img.permute(0, 3, 1, 2).contiguous()

    @staticmethod
    def pixel2point(img, coors, stride):
        img = img.permute(0, 2, 3, 1)
        return img[coors[:, 0], coors[:, 1] // stride, coors[:, 2] // stride]

    def point2frustum(self, point_feats, coors, stride):
        ucoors, inv = group(coors, self.ny, self.nx, stride)
        return ucoors, scatter_max(point_feats, inv, ucoors.shape[0])

    def forward(self, d: dict) -> dict:
        point_feats = d["point_feats"][-1]
        coors = d["coors"]
        bsz = int(coors[-1, 0]) + 1
        x = self.stem(self.frustum2pixel(d["voxel_feats"], d["voxel_coors"], bsz, 1))
        point_feats = self.point_stem(torch.cat([self.pixel2point(x, coors, 1), point_feats], 1))
        vc, ff = self.point2frustum(point_feats, coors, 1)
        x = self.fusion_stem(torch.cat([self.frustum2pixel(ff, vc, bsz, 1), x], 1))
        outs, out_points = [x], [point_feats]
        for i in range(len(self.strides)):
            s = self.strides[i]
            x = getattr(self, f"layer{i + 1}")(x)
            point_feats = self.point_fusion_layers[i](torch.cat([self.pixel2point(x, coors, s), point_feats], 1))
            vc, ff = self.point2frustum(point_feats, coors, s)
            fuse_out = self.pixel_fusion_layers[i](torch.cat([self.frustum2pixel(ff, vc, bsz, s), x], 1))
            x = fuse_out * self.attention_layers[i](fuse_out) + x
            outs.append(x)
            out_points.append(point_feats)
        for i in range(len(outs)):
            if outs[i].shape != outs[0].shape:
                outs[i] = F.interpolate(outs[i], size=outs[0].shape[2:], mode="bilinear", align_corners=True)
        outs[0] = torch.cat(outs, dim=1)
        out_points[0] = torch.cat(out_points, dim=1)
        for i in range(self.num_fuse):
            outs[0] = getattr(self, f"fuse_layer{i + 1}")(outs[0])
            out_points[0] = getattr(self, f"point_fuse_layer{i + 1}")(out_points[0])
        d["voxel_feats"] = outs
        d["point_feats_backbone"] = out_points
        return d


class FRHead(nn.Module):
    def __init__(self, num_classes, in_channels=128, middle=(128, 256, 128, 64), channels=64):
        super().__init__()
        self.conv_seg = nn.Linear(channels, num_classes)     # Base3DDecodeHead part: first
        self.mlps = nn.ModuleList()
        for c in middle:
            self.mlps.append(point_layer(in_channels, c))
            in_channels = c

    def forward(self, d: dict) -> torch.Tensor:
        backbone_points = d["point_feats_backbone"][0]
        enc_points = d["point_feats"][:-1]                    # encoder stages 64, 128, 256
        img = d["voxel_feats"][0].permute(0, 2, 3, 1)
        c = d["coors"]
        x = img[c[:, 0], c[:, 1], c[:, 2]]
        for i, mlp in enumerate(self.mlps):
            x = mlp(x)
            x = x + (backbone_points if i == 0 else enc_points[-i])
        return self.conv_seg(x)


class FrustumHead(nn.Module):
    """Auxiliary pixel head (training only): 1x1 conv with bias on voxel_feats[indices]."""

    def __init__(self, num_classes, channels=128, indices=0):
        super().__init__()
        self.conv_seg = nn.Conv2d(channels, num_classes, 1, padding=0)
        self.indices = indices

    def forward(self, d):
        return self.conv_seg(d["voxel_feats"][self.indices])


class FRNet(nn.Module):
    def __init__(self, dataset: str = "semantickitti"):
        super().__init__()
        cfg = CONFIGS[dataset]
        self.cfg = cfg
        self.backbone = FRNetBackbone(cfg["H"], cfg["W"])
        self.decode_head = FRHead(cfg["num_classes"])
        self.auxiliary_head = nn.ModuleList([FrustumHead(cfg["num_classes"], indices=i)
                                             for i in (0, 2, 3, 4)])
        self.voxel_encoder = FrustumFeatureEncoder()

    def forward(self, points: torch.Tensor, coors: torch.Tensor) -> torch.Tensor:
        d = {"voxels": points, "coors": coors, "H": self.cfg["H"], "W": self.cfg["W"]}
        d = self.backbone(self.voxel_encoder(d))
        return self.decode_head(d)


@torch.no_grad()
def forward_points(model: FRNet, points: torch.Tensor, info: dict = None,
                   tie_break: str = "numpy") -> torch.Tensor:
    """points [N, 4] float32 -> logits [N, num_classes] of the N input points (eval mode):
    RangeInterpolation on the fine grid, frustum coords on the network grid, forward, then the
    first N rows (FRHead.predict truncates to num_points)."""
    model.eval()
    cfg = model.cfg
    n = points.shape[0]
    pts, rinfo = range_interpolation(points.numpy(), cfg["H"], cfg["interp_W"], cfg["fov_up"], cfg["fov_down"],
                                     tie_break)
    if info is not None:
        info.update(rinfo)
    pts = torch.from_numpy(pts)
    coors = frustum_coords(pts, cfg["H"], cfg["W"], cfg["fov_up"], cfg["fov_down"])
    return model(pts, coors)[:n]


def build(dataset: str) -> FRNet:
    return FRNet(dataset)

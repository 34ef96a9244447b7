"""Fast self-tests (< 60 s) of the upstream references, each against an independent check:
dense torch conv3d / conv_transpose3d for the sparse convs, hand-made points for mmdet3d's
voxelization and FRNet's RangeInterpolation, and the parameter counts of docs/upstream.md.

Run from tests/python:  /usr/bin/python3 -m upstream.test_reference
"""
import sys
import time

import numpy as np
import torch

from . import frnet, limoe_stage1, mmdet3d_minkunet, mmdet3d_spvcnn
from . import sparse_ref as sp

FAILS = []


def check(cond, msg):
    if not cond:
        FAILS.append(msg)
        print("FAIL:", msg)


def close(a, b, msg, tol=1e-4):
    err = float((a - b).abs().max()) if a.numel() else 0.0
    scale = max(1.0, float(b.abs().max()) if b.numel() else 1.0)
    check(err <= tol * scale, f"{msg}: max err {err:.3g} (scale {scale:.3g})")


# ------------------------------------------------------------------ sparse conv vs dense conv3d

def _random_sparse(grid, density, cin, seed, batch=0, shift=(0, 0, 0)):
    g = torch.Generator().manual_seed(seed)
    occ = torch.rand(grid, generator=g) < density
    xyz = torch.nonzero(occ)
    coords = torch.cat([xyz + torch.tensor(shift), torch.full((xyz.shape[0], 1), batch)], 1).int()
    feats = torch.randn(xyz.shape[0], cin, generator=g, dtype=torch.float64)
    return coords, feats


def _dense(coords, feats, grid, stride=1, shift=(0, 0, 0)):
    d = feats.new_zeros(1, feats.shape[1], *grid)
    c = (coords[:, :3].long() - torch.tensor(shift)) // stride
    d[0, :, c[:, 0], c[:, 1], c[:, 2]] = feats.t()
    return d


def _read(dense, coords, stride=1, shift=(0, 0, 0)):
    c = (coords[:, :3].long() - torch.tensor(shift)) // stride
    return dense[0, :, c[:, 0], c[:, 1], c[:, 2]].t()


def _w3(kernel):
    """torchsparse [27, Cin, Cout] -> dense [Cout, Cin, 3, 3, 3] with dims (x, y, z)."""
    w = kernel.new_zeros(kernel.shape[2], kernel.shape[1], 3, 3, 3)
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                w[:, :, dx + 1, dy + 1, dz + 1] = kernel[(dz + 1) * 9 + (dy + 1) * 3 + (dx + 1)].t()
    return w


def _w2(kernel):
    """torchsparse [8, Cin, Cout] -> dense [Cout, Cin, 2, 2, 2] with dims (x, y, z)."""
    w = kernel.new_zeros(kernel.shape[2], kernel.shape[1], 2, 2, 2)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w[:, :, dx, dy, dz] = kernel[dx * 4 + dy * 2 + dz].t()
    return w


def test_sparse_conv_vs_dense():
    grid, shift = (10, 12, 8), (-5, 3, -2)           # negative coords too
    coords, feats = _random_sparse(grid, 0.3, 3, 1, shift=shift)
    g = torch.Generator().manual_seed(2)
    x = sp.SparseTensor(feats, coords)
    dense_in = _dense(coords, feats, grid, shift=shift)

    # submanifold k=3 at stride 1 (with bias)
    k3 = torch.randn(27, 3, 5, generator=g, dtype=torch.float64)
    bias = torch.randn(5, generator=g, dtype=torch.float64)
    y = sp.conv3d(x, k3, 3, bias=bias)
    ref = torch.nn.functional.conv3d(dense_in, _w3(k3), bias=bias, padding=1)
    close(y.feats, _read(ref, coords, shift=shift), "submanifold k=3 s=1 vs dense conv3d")
    check(torch.equal(y.coords, coords), "submanifold conv keeps coordinates")

    # k=1 matmul
    k1 = torch.randn(3, 4, generator=g, dtype=torch.float64)
    close(sp.conv3d(x, k1, 1).feats, feats @ k1, "k=1 conv = matmul")

    # strided k=2 s=2 at tensor stride 1. Dense grid aligned so that floor(c/2)*2 holds: shift even.
    grid, shift2 = (12, 12, 8), (-8, 4, -4)          # multiples of 4: dense strides align
    coords, feats = _random_sparse(grid, 0.3, 3, 3, shift=shift2)
    x = sp.SparseTensor(feats, coords)
    x.cache.cmaps[1] = coords   # as conv_input / initial_voxelize do before the first strided conv
    k2 = torch.randn(8, 3, 4, generator=g, dtype=torch.float64)
    y = sp.conv3d(x, k2, 2, stride=2)
    check(y.stride == 2, "k2s2 output stride 2")
    expect = torch.unique(torch.div(coords[:, :3].long(), 2, rounding_mode="floor") * 2, dim=0)
    got = torch.unique(y.coords[:, :3].long(), dim=0)
    check(torch.equal(expect, got), "k2s2 output coords = unique(floor(c/2)*2)")
    check(bool((y.coords[:, 3] == 0).all()), "k2s2 keeps the batch column last")
    dense_in = _dense(coords, feats, grid, shift=shift2)
    ref = torch.nn.functional.conv3d(dense_in, _w2(k2), stride=2)
    close(y.feats, _read(ref, y.coords, stride=2, shift=shift2), "strided k=2 s=2 vs dense conv3d")

    # second level (tensor stride 2 -> 4): offsets scale with the tensor stride
    k2b = torch.randn(8, 4, 6, generator=g, dtype=torch.float64)
    z = sp.conv3d(y, k2b, 2, stride=2)
    coarse_grid = tuple(n // 2 for n in grid)
    dense_mid = _dense(y.coords, y.feats, coarse_grid, stride=2, shift=shift2)
    ref2 = torch.nn.functional.conv3d(dense_mid, _w2(k2b), stride=2)
    close(z.feats, _read(ref2, z.coords, stride=4, shift=shift2), "k2s2 at tensor stride 2 vs dense")

    # submanifold k=3 at tensor stride 2: neighbours at +-2
    k3b = torch.randn(27, 4, 4, generator=g, dtype=torch.float64)
    w = sp.conv3d(y, k3b, 3)
    ref3 = torch.nn.functional.conv3d(dense_mid, _w3(k3b), padding=1)
    close(w.feats, _read(ref3, y.coords, stride=2, shift=shift2), "submanifold k=3 at stride 2 vs dense")

    # transposed k=2 s=2 from stride 2 back to stride 1, reusing the encoder's kernel map
    kt = torch.randn(8, 4, 3, generator=g, dtype=torch.float64)
    t = sp.conv3d(w, kt, 2, stride=2, transposed=True)
    check(t.stride == 1 and t.coords is x.cache.cmaps[1], "transposed conv outputs on cmaps[1]")
    dense_w = _dense(w.coords, w.feats, coarse_grid, stride=2, shift=shift2)
    reft = torch.nn.functional.conv_transpose3d(dense_w, _w2(kt).transpose(0, 1), stride=2)
    close(t.feats, _read(reft, coords, shift=shift2), "transposed k=2 s=2 vs dense conv_transpose3d")

    # two batches never mix
    c0, f0 = _random_sparse((6, 6, 6), 0.5, 2, 5, batch=0)
    c1, f1 = _random_sparse((6, 6, 6), 0.5, 2, 6, batch=1)
    xb = sp.SparseTensor(torch.cat([f0, f1]), torch.cat([c0, c1]))
    kk = torch.randn(27, 2, 2, generator=g, dtype=torch.float64)
    yb = sp.conv3d(xb, kk, 3)
    y0 = sp.conv3d(sp.SparseTensor(f0, c0), kk, 3)
    close(yb.feats[:f0.shape[0]], y0.feats, "batch 0 unaffected by batch 1")


def test_kernel_offset_order():
    o3 = sp.kernel_offsets(3, 1)
    check(o3[0].tolist() == [-1, -1, -1] and o3[1].tolist() == [0, -1, -1] and o3[3].tolist() == [-1, 0, -1]
          and o3[9].tolist() == [-1, -1, 0] and o3[13].tolist() == [0, 0, 0], "k=3 order: x fastest")
    o2 = sp.kernel_offsets(2, 4)
    check(o2[1].tolist() == [0, 0, 4] and o2[2].tolist() == [0, 4, 0] and o2[4].tolist() == [4, 0, 0],
          "k=2 order: z fastest, scaled by tensor stride")


def test_trilinear():
    coords, feats = _random_sparse((6, 6, 6), 1.0, 2, 9)
    x = sp.SparseTensor(feats, coords, 1)
    pts = torch.tensor([[1.0, 2.0, 3.0, 0.0], [1.25, 2.5, 3.75, 0.0]], dtype=torch.float64)
    idx, w = sp.trilinear_neighbors(pts, x)
    out = sp.devoxelize(feats, idx, w)
    lut = {tuple(c[:3].tolist()): i for i, c in enumerate(coords)}
    close(out[0], feats[lut[(1, 2, 3)]], "devoxelize at a voxel corner = that voxel", 1e-6)
    ref = feats.new_zeros(2)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                wx = 0.25 if dx else 0.75
                wy = 0.5
                wz = 0.75 if dz else 0.25
                ref += wx * wy * wz * feats[lut[(1 + dx, 2 + dy, 3 + dz)]]
    close(out[1], ref, "trilinear weights", 1e-6)
    # tensor stride 4 with missing corners: weights renormalised over the present ones
    corners = [(dx, dy, dz) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1) if (dx + dy + dz) % 3 != 1]
    cc = torch.tensor([[4 + 4 * dx, 4 + 4 * dy, 4 + 4 * dz, 0] for dx, dy, dz in corners]).int()
    ff = torch.randn(len(corners), 3, dtype=torch.float64)
    v4 = sp.SparseTensor(ff, cc, 4)
    p = torch.tensor([[5.0, 6.0, 7.0, 0.0]], dtype=torch.float64)
    idx, w = sp.trilinear_neighbors(p, v4)
    lo, hi = (1.0, 2.0, 3.0), (3.0, 2.0, 1.0)
    raw = [(lo[0] if dx else hi[0]) * (lo[1] if dy else hi[1]) * (lo[2] if dz else hi[2]) / 64.0
           for dx, dy, dz in corners]
    ref = sum(r * ff[i] for i, r in enumerate(raw)) / (sum(raw) + 1e-8)
    close(sp.devoxelize(ff, idx, w)[0], ref, "trilinear at stride 4 with missing corners", 1e-9)
    check(int((idx[0] < 0).sum()) == 8 - len(corners), "missing corners reported as -1")


# ------------------------------------------------------------------ mmdet3d voxelization

def test_minkunet_voxelization():
    # In float32, 0.025f/0.05f == 0.5 and 0.125f/0.05f == 2.5 exactly: round half to even gives 0
    # and 2 (half away from zero would give 1 and 3); 0.175f/0.05f == 3.5 -> 4.
    pts = torch.tensor([[0.10, 0.0, 0.0, 0.1],     # c = (2, 0, 0)
                        [0.0, 0.025, 0.0, 0.2],    # (0, 0, 0): y 0.5 -> 0
                        [0.11, 0.01, 0.0, 0.3],    # (2, 0, 0): same voxel as point 0, not kept
                        [0.125, 0.0, 0.0, 0.4],    # 0.125/0.05 = 2.5 -> 2 (half to even)
                        [0.175, 0.0, 0.0, 0.5],    # 3.5 -> 4
                        [-0.05, 0.0, 0.0, 0.6]],   # -1 -> min shift
                       dtype=torch.float32)
    q = (pts[:, :3] / pts.new_tensor([0.05] * 3))
    c = torch.round(q).int()
    check(c[:, 0].tolist() == [2, 0, 2, 2, 4, -1] and c[1, 1] == 0 and q[3, 0] == 2.5 and q[1, 1] == 0.5,
          f"round(p/0.05) half to even: {q.tolist()}")
    feats, coords, p2v = mmdet3d_minkunet.voxelize_minkunet(pts)
    # after min shift x = c + 1: voxels sorted by x: {0 (pt5), 1 (pt1), 3 (pts 0,2,3), 5 (pt4)}
    check(coords[:, 0].tolist() == [0, 1, 3, 5] and coords.shape[1] == 4 and bool((coords[:, 3] == 0).all()),
          f"voxel coords sorted, batch last: {coords.tolist()}")
    check(feats[:, 3].tolist() == [pts[5, 3].item(), pts[1, 3].item(), pts[0, 3].item(), pts[4, 3].item()],
          "voxel feature = raw channels of the first point in input order")
    check(p2v.tolist() == [2, 1, 2, 2, 3, 0], f"point2voxel map: {p2v.tolist()}")


# ------------------------------------------------------------------ FRNet RangeInterpolation

def _pt(yaw_px, row, r, W, H, fov_up, fov_down, inten):
    """A point at the centre of pixel (row, yaw_px) of the (H, W) grid at range r."""
    fu, fd = np.radians(fov_up), np.radians(fov_down)
    yaw = ((yaw_px + 0.5) / W * 2 - 1) * np.pi
    pitch = (1 - (row + 0.5) / H) * (abs(fd) + abs(fu)) - abs(fd)
    az = -yaw
    return [r * np.cos(pitch) * np.cos(az), r * np.cos(pitch) * np.sin(az), r * np.sin(pitch), inten]


def test_range_interpolation():
    H, W, fu, fd = 4, 16, 3.0, -25.0
    rows = [
        _pt(3, 1, 10.0, W, H, fu, fd, 0.9),    # 0: owner of (1,3) -> pixel treated EMPTY (idx 0)
        _pt(1, 1, 10.0, W, H, fu, fd, 0.1),    # 1: (1,1)
        _pt(3, 1, 20.0, W, H, fu, fd, 0.2),    # 2: farther point on (1,3): loses to point 0
        _pt(5, 1, 12.0, W, H, fu, fd, 0.3),    # 3: (1,5)
        _pt(7, 2, 8.0, W, H, fu, fd, 0.4),     # 4: (2,7)
        _pt(9, 2, 6.0, W, H, fu, fd, 0.5),     # 5: (2,9)
        _pt(11, 2, 4.0, W, H, fu, fd, 0.6),    # 6: (2,11)
        _pt(12, 2, 4.0, W, H, fu, fd, 0.7),    # 7: (2,12): (2,11)-(2,12) adjacent, nothing between
        _pt(0, 3, 5.0, W, H, fu, fd, 0.8),     # 8: (3,0)
        _pt(15, 3, 5.0, W, H, fu, fd, 0.8),    # 9: (3,15): no wrap-around fill
    ]
    pts = np.array(rows, dtype=np.float32)
    out, info = frnet.range_interpolation(pts, H, W, fu, fd)
    # expected fills, row-major: (1,2) from 1 & 0? no: (1,3) is "empty" (point 0) so (1,2) has an
    # empty right neighbour -> no fill; (1,3) itself: left (1,2) empty -> no; (1,4): left (1,3)
    # empty -> no. Row 2: (2,8) = mean(4,5), (2,10) = mean(5,6).
    check(info["num_interpolated"] == 2, f"two interpolated points, got {info['num_interpolated']}")
    check(info["point0_pixel_treated_empty"], "pixel owned by point 0 is treated as empty")
    if out.shape[0] == pts.shape[0] + 2:
        check(np.array_equal(out[10], (pts[4] + pts[5]) / 2) and np.array_equal(out[11], (pts[5] + pts[6]) / 2),
              "new points = float32 mean of left/right owners, row-major order")
    # fill through the point-0 pixel: make (1,2) and (1,4) owned, (1,3) by point 0 -> (1,3) filled
    rows2 = [_pt(3, 1, 10.0, W, H, fu, fd, 0.9), _pt(2, 1, 10.0, W, H, fu, fd, 0.1),
             _pt(4, 1, 10.0, W, H, fu, fd, 0.3), _pt(5, 0, 3.0, W, H, fu, fd, 0.3)]
    pts2 = np.array(rows2, dtype=np.float32)
    out2, info2 = frnet.range_interpolation(pts2, H, W, fu, fd)
    check(info2["num_interpolated"] == 1 and np.array_equal(out2[4], (pts2[1] + pts2[2]) / 2),
          "point 0's pixel gets an interpolated point when both neighbours are owned")
    # equal depth on one pixel (same xyz, other intensity): "stable" -> the lower index owns it
    rows3 = [_pt(9, 0, 3.0, W, H, fu, fd, 0.0), _pt(2, 1, 10.0, W, H, fu, fd, 0.1),
             _pt(2, 1, 10.0, W, H, fu, fd, 0.7), _pt(4, 1, 10.0, W, H, fu, fd, 0.3)]
    pts3 = np.array(rows3, dtype=np.float32)
    out4, info4 = frnet.range_interpolation(pts3, H, W, fu, fd, tie_break="stable")
    check(len(info4["depth_ties"]) == 1 and info4["depth_ties"][0]["owner"] == 1
          and np.isclose(out4[4, 3], (0.1 + 0.3) / 2), f"stable tie-break: lowest index wins {info4['depth_ties']}")
    # the loop form of upstream, for random clouds, equals the vectorised one
    g = np.random.default_rng(0)
    cloud = g.normal(size=(3000, 4)).astype(np.float32) * np.array([20, 20, 2, 1], np.float32)
    out3, _ = frnet.range_interpolation(cloud, 16, 64, fu, fd)
    check(np.array_equal(out3, _range_interp_loop(cloud, 16, 64, fu, fd)), "vectorised == upstream loop form")


def _range_interp_loop(pts, H, W, fov_up, fov_down):
    """Straight transcription of the upstream per-pixel loop (written independently)."""
    fu, fd = fov_up / 180.0 * np.pi, fov_down / 180.0 * np.pi
    fov = abs(fd) + abs(fu)
    depth = np.linalg.norm(pts[:, :3], 2, axis=1)
    px = np.floor(0.5 * (-np.arctan2(pts[:, 1], pts[:, 0]) / np.pi + 1.0) * W)
    py = np.floor((1.0 - (np.arcsin(pts[:, 2] / depth) + abs(fd)) / fov) * H)
    px = np.maximum(0, np.minimum(W - 1, px)).astype(np.int64)
    py = np.maximum(0, np.minimum(H - 1, py)).astype(np.int64)
    order = np.argsort(depth)[::-1]
    idx = np.full((H, W), -1, np.int64)
    img = np.full((H, W, 4), -1, np.float32)
    idx[py[order], px[order]] = np.arange(len(pts))[order]
    img[py[order], px[order]] = pts[order]
    mask = (idx > 0).astype(np.int32)
    new = []
    for y in range(H):
        for x in range(W):
            if mask[y, x]:
                continue
            if x - 1 >= 0 and x + 1 < W and mask[y, x - 1] and mask[y, x + 1]:
                m = (img[y, x - 1] + img[y, x + 1]) / 2
                mask[y, x] = 1
                img[y, x] = m
                new.append(m)
    return np.concatenate([pts, np.array(new, np.float32)]) if new else pts


# ------------------------------------------------------------------ keys and parameter counts

def test_counts():
    m = mmdet3d_minkunet.build("semantickitti")
    check(sum(p.numel() for p in m.backbone.parameters()) == 37873280, "MinkUNet-34 backbone params")
    sd = m.state_dict()
    check(len(sd) == 380, f"MinkUNet-34 + head: 380 state_dict entries, got {len(sd)}")
    check(list(sd)[0] == "backbone.conv_input.0.net.0.kernel" and list(sd)[-1] == "decode_head.conv_seg.bias",
          "MinkUNet first/last key")
    check(tuple(sd["backbone.encoder.0.0.net.0.kernel"].shape) == (8, 32, 32), "k2 kernel [8, Cin, Cout]")
    check(tuple(sd["backbone.encoder.1.1.downsample.0.kernel"].shape) == (32, 64), "k1 kernel [Cin, Cout]")
    check(tuple(sd["backbone.decoder.0.1.0.net.0.kernel"].shape) == (27, 384, 256), "dec1 concat 256+128")
    check(tuple(sd["decode_head.conv_seg.weight"].shape) == (19, 96), "KITTI head 19 rows (no ignore row)")
    check(tuple(mmdet3d_minkunet.build("nuscenes").state_dict()["decode_head.conv_seg.weight"].shape) == (16, 96),
          "nuScenes head 16 rows")
    s = mmdet3d_spvcnn.build("semantickitti")
    check(sum(p.numel() for p in s.backbone.parameters()) == 37927968, "SPVCNN-34 backbone params")
    check(len(s.state_dict()) == 401, f"SPVCNN entries 401, got {len(s.state_dict())}")
    for ds, n in (("nuscenes", 10027829), ("semantickitti", 10029572)):
        f = frnet.build(ds)
        check(sum(p.numel() for p in f.parameters()) == n, f"FRNet {ds} params incl. all heads = {n}")
        keys = list(f.state_dict())
        check(keys[0] == "backbone.stem.0.weight" and keys[-1] == "voxel_encoder.compression_layers.0.bias",
              "FRNet order: backbone first, voxel_encoder last")
    ren = limoe_stage1.rename_backbone(m.state_dict())
    check(list(ren)[0] == "backbone_3d.conv0.0.conv.kernel" and "backbone_3d.block5.0.downsample.norm.running_var" in ren,
          "LiMoE stage-1 renaming")
    check(len(ren) == 378, f"LiMoE backbone entries 378, got {len(ren)}")


# ------------------------------------------------------------------ whole MinkUNet vs a dense emulation

def _dense_minkunet(bb, feats, coords, grid):
    """The MinkUNet backbone on dense grids: each stride-s tensor is (values, occupancy mask);
    submanifold conv = conv3d(padding 1) then mask, k2s2 = conv3d(stride 2) on the max-pooled mask,
    transposed = conv_transpose3d then the encoder's mask at the finer stride. Independent of
    sparse_ref's kernel maps."""
    F_ = torch.nn.functional

    def bn(m, x, mask):
        y = F_.batch_norm(x, m.running_mean, m.running_var, m.weight, m.bias, False, 0.0, m.eps)
        return y * mask

    def conv(c, x, mask_in, mask_out):
        if c.kernel_size == 1:
            return torch.einsum("bcxyz,cd->bdxyz", x, c.kernel) * mask_out
        if c.kernel_size == 3:
            return F_.conv3d(x, _w3(c.kernel), padding=1) * mask_out
        if not c.transposed:
            return F_.conv3d(x, _w2(c.kernel), stride=2) * mask_out
        return F_.conv_transpose3d(x, _w2(c.kernel).transpose(0, 1), stride=2) * mask_out

    def convmodule(m, x, mi, mo):
        layers = list(m.net)
        y = bn(layers[1], conv(layers[0], x, mi, mo), mo)
        return torch.relu(y) if len(layers) > 2 else y

    def block(b, x, m):
        n = list(b.net)
        y = torch.relu(bn(n[1], conv(n[0], x, m, m), m))
        y = bn(n[4], conv(n[3], y, m, m), m)
        if isinstance(b.downsample, torch.nn.Identity):
            r = x
        else:
            r = bn(b.downsample[1], conv(b.downsample[0], x, m, m), m)
        return torch.relu(y + r)

    x = _dense(coords, feats, grid)
    m = _dense(coords, feats.new_ones(feats.shape[0], 1), grid)
    for cm in bb.conv_input:
        x = convmodule(cm, x, m, m)
    laterals, masks = [x], [m]
    for layer in bb.encoder:
        mo = torch.nn.functional.max_pool3d(m, 2)
        x = convmodule(layer[0], x, m, mo)
        m = mo
        for b in list(layer)[1:]:
            x = block(b, x, m)
        laterals.append(x)
        masks.append(m)
    for i, (up, blocks) in enumerate(bb.decoder):
        mf = masks[-2 - i]
        x = torch.cat([convmodule(up, x, m, mf), laterals[-2 - i]], dim=1)
        m = mf
        for b in blocks:
            x = block(b, x, m)
    return _read(x, coords)


def test_minkunet_vs_dense_emulation():
    g = torch.Generator().manual_seed(4)
    from . import weights
    model = mmdet3d_minkunet.MinkUNetBackbone(encoder_blocks=(1, 1, 1, 1), decoder_blocks=(1, 1, 1, 1))
    weights.randomize_(model, 3)
    model = model.double().eval()
    grid = (32, 16, 16)
    occ = torch.rand(grid, generator=g) < 0.1
    xyz = torch.nonzero(occ)
    coords = torch.cat([xyz, torch.zeros(xyz.shape[0], 1, dtype=torch.long)], 1).int()
    feats = torch.randn(xyz.shape[0], 4, generator=g, dtype=torch.float64)
    with torch.no_grad():
        got = model(feats, coords)
        ref = _dense_minkunet(model, feats, coords, grid)
    check(float(ref.abs().mean()) > 1e-2, "dense emulation output not degenerate")
    close(got, ref, "MinkUNet (sparse reference) vs dense emulation", 1e-9)


# ------------------------------------------------------------------ whole nets, tiny input

def test_tiny_forward():
    g = torch.Generator().manual_seed(0)
    pts = torch.randn(600, 4, generator=g) * torch.tensor([3.0, 3.0, 0.5, 0.3])
    for mod in (mmdet3d_minkunet, mmdet3d_spvcnn):
        m = mod.build("nuscenes")
        out = mod.forward_points(m, pts)
        check(out.shape == (600, 16) and bool(torch.isfinite(out).all()), f"{mod.__name__} tiny forward")
        # permuting the input points only permutes the logits (voxel order must not matter)
        # when no two points share a voxel's "first point" choice: use unique-voxel points.
        feats, coords, p2v = mmdet3d_minkunet.voxelize_minkunet(pts)
        perm = torch.randperm(feats.shape[0], generator=g)
        a = m(feats, coords)
        b = m(feats[perm], coords[perm])
        close(b, a[perm], f"{mod.__name__}: voxel order does not matter", 1e-4)
    f = frnet.build("nuscenes")
    pts = torch.randn(2000, 4, generator=g) * torch.tensor([15.0, 15.0, 1.0, 30.0])
    out = frnet.forward_points(f, pts)
    check(out.shape == (2000, 17) and bool(torch.isfinite(out).all()), "FRNet tiny forward")


# ------------------------------------------------------------------ checkpoint container

def test_checkpoint_container():
    import os
    import pickletools
    import tempfile
    import zipfile
    from . import checkpoints
    model = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.BatchNorm1d(4))
    meta = checkpoints.dataset_meta("semantickitti")
    with tempfile.TemporaryDirectory() as d:
        for sched, ddp in (("multistep", False), ("onecycle", True)):
            path = os.path.join(d, f"{sched}.pth")
            checkpoints.save_like_mmengine(path, model, meta, "model = dict()", experiment_name="x",
                                           schedule=sched, amp=sched == "onecycle", ddp_prefix=ddp, it=100)
            z = zipfile.ZipFile(path)
            pkl = z.read([n for n in z.namelist() if n.endswith("data.pkl")][0])
            globs = set()
            ops = list(pickletools.genops(pkl))
            for i, (op, arg, _) in enumerate(ops):
                if op.name == "GLOBAL":
                    globs.add(arg)
                elif op.name == "STACK_GLOBAL":
                    globs.add(f"{ops[i - 2][1]} {ops[i - 1][1]}")
            check("mmengine.logging.history_buffer HistoryBuffer" in globs, f"HistoryBuffer referenced: {globs}")
            check("numpy.core.multiarray scalar" in globs, "numpy scalar in meta")
            if sched == "multistep":
                check("collections Counter" in globs, "MultiStepLR milestones Counter")
            else:
                check("mmengine.optim.scheduler.param_scheduler OneCycleParamScheduler" in globs,
                      f"OneCycle anneal_func reference: {globs}")
            ck = torch.load(path)
            keys = list(ck["state_dict"])
            check(keys[0] == ("module.0.weight" if ddp else "0.weight"), f"ddp prefix {ddp}: {keys[0]}")
            check(type(ck["meta"]["seed"]).__name__ == "int64" and
                  isinstance(ck["meta"]["dataset_meta"]["seg_label_mapping"], np.ndarray), "numpy in meta")
            check(("loss_scaler" in ck["optimizer"]) == (sched == "onecycle"), "AMP loss_scaler")


def main():
    t0 = time.time()
    for name, fn in list(globals().items()):
        if name.startswith("test_") and callable(fn):
            t = time.time()
            fn()
            print(f"{name}: {time.time() - t:.1f} s")
    print(f"{len(FAILS)} failure(s), {time.time() - t0:.1f} s")
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())

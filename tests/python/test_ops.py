"""torch.ops.limoe.* from Python: liblimoe_ops loaded with torch.ops.load_library, every op
against a pure-PyTorch reference, gradients with torch.autograd.gradcheck, TorchScript, and
thread-count determinism.

Usage: python3 test_ops.py /path/to/liblimoe_ops.so   (or LIMOE_OPS_LIBRARY=/path ...)
Not for: C++ behaviour the C++ tests already cover in depth (tests/ops/).
"""
import math
import os
import sys
import unittest

import torch  # a missing torch must fail the test: python3-torch is a declared dependency
import torch.nn.functional as F

LIBRARY = None


def setUpModule():
    global LIBRARY
    LIBRARY = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("LIMOE_OPS_LIBRARY")
    if not LIBRARY or not os.path.exists(LIBRARY):
        raise RuntimeError(f"liblimoe_ops not found: pass its path (got {LIBRARY!r})")
    torch.ops.load_library(LIBRARY)
    torch.manual_seed(0)


ops = lambda: torch.ops.limoe  # noqa: E731 (resolved after load_library)


def random_coords(n, lo, hi, batches):
    """Unique sorted coords [M, 4] int32 via the reference sort-unique (not the op)."""
    xyz = torch.randint(-lo, hi, (n, 3))
    b = torch.randint(0, batches, (n, 1))
    return torch.unique(torch.cat([b, xyz], 1), dim=0).int()


def kernel_offsets(K, d):
    c = (K - 1) // 2 if K % 2 else 0
    return [((i - c) * d, (j - c) * d, (l - c) * d) for i in range(K) for j in range(K) for l in range(K)]


def dense_reference(feats, coords, weight, K, s, d, transposed, out_coords, batches, half=8):
    """docs/architecture.md §5: dense conv3d / conv_transpose3d on a grid, read at out_coords."""
    pad = (K - 1) // 2 * d if K % 2 else 0
    cin, cout = weight.shape[1], weight.shape[2]
    w = weight.view(K, K, K, cin, cout)
    if not transposed:
        extent, shift_in, shift_out = 2 * half + d * (K - 1) + s, half, half // s
    else:
        extent, shift_in, shift_out = 2 * half // s + 2 + d * K, half // s, half
    x = torch.zeros(batches, cin, extent, extent, extent, dtype=feats.dtype)
    c = coords.long()
    x[c[:, 0], :, c[:, 1] + shift_in, c[:, 2] + shift_in, c[:, 3] + shift_in] = feats
    if not transposed:
        y = F.conv3d(x, w.permute(4, 3, 0, 1, 2), stride=s, padding=pad, dilation=d)
    else:
        y = F.conv_transpose3d(x, w.permute(3, 4, 0, 1, 2), stride=s, padding=pad, dilation=d)
    o = out_coords.long()
    return y[o[:, 0], :, o[:, 1] + shift_out, o[:, 2] + shift_out, o[:, 3] + shift_out]


class Registration(unittest.TestCase):
    def test_every_op_is_there(self):
        for name in ["voxelize", "sparse_conv3d", "build_kernel_map", "sparse_conv3d_mapped",
                     "scatter_reduce", "scatter_max", "range_project", "devoxelize",
                     "segment_mean", "dense_linear", "library_version"]:
            self.assertTrue(hasattr(ops(), name), name)
        self.assertRegex(ops().library_version(), r"^\d+\.\d+\.\d+$")


class DenseLinear(unittest.TestCase):
    def test_equals_torch_linear_on_the_concatenation(self):
        torch.manual_seed(0)
        a = torch.randn(300, 40, dtype=torch.float64)
        planes = torch.randn(24, 300, dtype=torch.float64)  # its transpose: a strided input
        w = torch.randn(50, 64, dtype=torch.float64)
        b = torch.randn(50, dtype=torch.float64)
        ref = torch.nn.functional.linear(torch.cat([a, planes.t()], 1), w, b)
        got = ops().dense_linear([a, planes.t()], w, b)
        self.assertTrue(torch.allclose(got, ref, rtol=1e-12, atol=1e-12))
        # bf16 weight: fp32 result on the bf16-rounded inputs and weight
        wb = w.float().bfloat16()
        got16 = ops().dense_linear([a.float(), planes.t().float()], wb, b.float())
        self.assertEqual(got16.dtype, torch.float32)
        ref16 = torch.nn.functional.linear(torch.cat([a, planes.t()], 1).float().bfloat16().double(),
                                           wb.double(), b)
        self.assertLess((got16.double() - ref16).abs().max().item(), 1e-3)

    def test_refuses_gradients(self):
        w = torch.randn(3, 4, requires_grad=True)
        with self.assertRaisesRegex(RuntimeError, "inference only"):
            ops().dense_linear([torch.randn(5, 4)], w, None)


class Voxelize(unittest.TestCase):
    def test_equals_sort_unique(self):
        for dtype in (torch.float32, torch.float64):
            for n in (0, 1, 50, 3000):
                pts = (torch.rand(n, 3, dtype=torch.float64) * 6 - 3).to(dtype)
                batch = torch.randint(0, 3, (n,))
                coords, inverse = ops().voxelize(pts, batch, [0.5, 0.25, 1.0])
                size = torch.tensor([0.5, 0.25, 1.0], dtype=torch.float64)
                keys = torch.cat([batch[:, None], torch.floor(pts.double() / size).long()], 1)
                want, want_inv = torch.unique(keys, dim=0, return_inverse=True)
                self.assertEqual(coords.dtype, torch.int32)
                self.assertTrue(torch.equal(coords.long(), want.view(-1, 4)))
                self.assertTrue(torch.equal(inverse, want_inv))

    def test_errors_name_the_argument(self):
        pts = torch.rand(4, 3)
        pts[1, 0] = float("nan")
        with self.assertRaisesRegex(RuntimeError, "points_xyz.*not finite"):
            ops().voxelize(pts, torch.zeros(4, dtype=torch.long), [1.0, 1.0, 1.0])
        with self.assertRaisesRegex(RuntimeError, "batch"):
            ops().voxelize(torch.rand(4, 3), torch.zeros(4, dtype=torch.int32), [1.0, 1.0, 1.0])


class RangeProject(unittest.TestCase):
    def test_equals_the_formula(self):
        for dtype in (torch.float32, torch.float64):
            pts = (torch.randn(4000, 3, dtype=torch.float64) * 20).to(dtype)
            H, W, up, down = 64, 2048, 3.0, -25.0
            rows, cols, depth = ops().range_project(pts, H, W, up, down)
            p = pts.double()
            d = p.norm(dim=1)
            yaw = -torch.atan2(p[:, 1], p[:, 0])
            pitch = torch.asin(p[:, 2] / d)
            fov = (abs(up) + abs(down)) / 180 * math.pi
            u = 0.5 * (yaw / math.pi + 1.0) * W
            v = (1.0 - (pitch + abs(down) / 180 * math.pi) / fov) * H
            want_c = torch.floor(u).clamp(0, W - 1).long()
            want_r = torch.floor(v).clamp(0, H - 1).long()
            # Vectorised atan2/asin may differ from libm in the last bit: ignore points within
            # 1e-9 of a pixel border.
            safe = ((u - torch.round(u)).abs() > 1e-9) & ((v - torch.round(v)).abs() > 1e-9)
            self.assertTrue(torch.equal(cols[safe], want_c[safe]))
            self.assertTrue(torch.equal(rows[safe], want_r[safe]))
            self.assertGreater(int(safe.sum()), 3990)
            self.assertEqual(depth.dtype, dtype)
            self.assertTrue(torch.allclose(depth.double(), d, rtol=1e-6))


class Scatter(unittest.TestCase):
    def test_reductions_equal_torch(self):
        for dtype in (torch.float32, torch.float64):
            src = torch.randn(600, 7, dtype=dtype)
            index = torch.randint(0, 50, (600,))
            size = 60  # targets 50..59 are empty
            tol = 1e-5 if dtype == torch.float32 else 1e-12
            want_sum = torch.zeros(size, 7, dtype=dtype).index_add_(0, index, src)
            self.assertTrue(torch.allclose(ops().scatter_reduce(src, index, size, "sum"), want_sum, atol=tol))
            count = torch.bincount(index, minlength=size).clamp(min=1).to(dtype)[:, None]
            self.assertTrue(torch.allclose(ops().scatter_reduce(src, index, size, "mean"), want_sum / count, atol=tol))
            want_max = torch.zeros(size, 7, dtype=dtype).scatter_reduce(
                0, index[:, None].expand(-1, 7), src, "amax", include_self=False)
            out, arg = ops().scatter_max(src, index, size)
            self.assertTrue(torch.equal(out, want_max))
            self.assertTrue(torch.equal(ops().scatter_reduce(src, index, size, "max"), want_max))
            hit = arg >= 0
            self.assertTrue(torch.equal(torch.gather(src, 0, arg.clamp(min=0))[hit], out[hit]))
            self.assertTrue(torch.equal(hit, (torch.bincount(index, minlength=size) > 0)[:, None].expand(-1, 7)))

    def test_segment_mean_skips_negative_ids(self):
        feats = torch.randn(300, 4, dtype=torch.float64)
        ids = torch.randint(-1, 20, (300,))
        out = ops().segment_mean(feats, ids, 25)
        keep = ids >= 0
        want = torch.zeros(25, 4, dtype=torch.float64).index_add_(0, ids[keep], feats[keep])
        want /= torch.bincount(ids[keep], minlength=25).clamp(min=1)[:, None]
        self.assertTrue(torch.allclose(out, want, atol=1e-12))

    def test_gradcheck(self):
        src = torch.randn(30, 3, dtype=torch.float64, requires_grad=True)
        index = torch.randint(0, 8, (30,))
        for reduce in ("sum", "mean", "max"):
            self.assertTrue(torch.autograd.gradcheck(
                lambda x: ops().scatter_reduce(x, index, 10, reduce), (src,)))
        ids = torch.randint(-1, 6, (30,))
        self.assertTrue(torch.autograd.gradcheck(lambda x: ops().segment_mean(x, ids, 6), (src,)))


class Devoxelize(unittest.TestCase):
    def reference(self, feats, coords, points, batch):
        table = {tuple(c): r for r, c in enumerate(coords.tolist())}
        out = torch.zeros(points.shape[0], feats.shape[1], dtype=feats.dtype)
        for i, (p, b) in enumerate(zip(points.double().tolist(), batch.tolist())):
            base = [math.floor(v) for v in p]
            acc, total = torch.zeros(feats.shape[1], dtype=feats.dtype), 0.0
            for dx in (0, 1):
                for dy in (0, 1):
                    for dz in (0, 1):
                        c = (b, base[0] + dx, base[1] + dy, base[2] + dz)
                        w = 1.0
                        for a, dd in enumerate((dx, dy, dz)):
                            f = p[a] - base[a]
                            w *= f if dd else 1 - f
                        if c in table and w > 0:
                            acc += w * feats[table[c]]
                            total += w
            if total > 0:
                out[i] = acc / total
        return out

    def test_equals_naive_and_gradcheck(self):
        coords = random_coords(80, 3, 3, 2)
        feats = torch.randn(coords.shape[0], 3, dtype=torch.float64)
        points = torch.rand(40, 3, dtype=torch.float64) * 6 - 3
        batch = torch.randint(0, 2, (40,))
        out = ops().devoxelize(feats, coords, points, batch)
        self.assertTrue(torch.allclose(out, self.reference(feats, coords, points, batch), atol=1e-12))
        f = feats.clone().requires_grad_(True)
        self.assertTrue(torch.autograd.gradcheck(lambda x: ops().devoxelize(x, coords, points, batch), (f,)))


class SparseConv(unittest.TestCase):
    def test_equals_dense_conv(self):
        fine = random_coords(600, 8, 8, 2)
        for dtype in (torch.float32, torch.float64):
            for K, s, d, transposed in [(3, 1, 1, False), (2, 2, 1, False), (3, 2, 1, False),
                                        (5, 1, 1, False), (3, 1, 2, False), (2, 2, 1, True),
                                        (3, 2, 1, True), (3, 1, 1, True), (1, 1, 1, False)]:
                with self.subTest(dtype=dtype, K=K, s=s, d=d, transposed=transposed):
                    weight = torch.randn(K ** 3, 5, 20, dtype=dtype)
                    coords, out_given = fine, None
                    if transposed and s > 1:
                        coords = ops().build_kernel_map(fine, 1, s, 1, False, None)[0]
                        out_given = fine
                    feats = torch.randn(coords.shape[0], 5, dtype=dtype)
                    out, out_coords = ops().sparse_conv3d(feats, coords, weight, K, s, d, transposed, out_given)
                    want = dense_reference(feats, coords, weight, K, s, d, transposed, out_coords, 2)
                    tol = 2e-4 if dtype == torch.float32 else 1e-11
                    self.assertTrue(torch.allclose(out, want, atol=tol, rtol=tol))

    def test_kernel_map_equals_brute_force(self):
        coords = random_coords(120, 4, 4, 2)
        for K, s in [(3, 1), (2, 2), (3, 2)]:
            out_coords, in_index, out_index, counts = ops().build_kernel_map(coords, K, s, 1, False, None)
            want_out = torch.unique(torch.cat([coords[:, :1], torch.div(coords[:, 1:], s, rounding_mode="floor")], 1), dim=0)
            self.assertTrue(torch.equal(out_coords, want_out.int()))
            pairs = []
            for k, (dx, dy, dz) in enumerate(kernel_offsets(K, 1)):
                target = torch.cat([out_coords[:, :1], out_coords[:, 1:] * s + torch.tensor([dx, dy, dz], dtype=torch.int32)], 1)
                eq = (target[:, None, :] == coords[None, :, :]).all(-1)
                o, i = eq.nonzero(as_tuple=True)
                pairs += [(k, a, b) for a, b in zip(o.tolist(), i.tolist())]
            got, start = [], 0
            for k, c in enumerate(counts.tolist()):
                got += [(k, o, i) for o, i in zip(out_index[start:start + c].tolist(), in_index[start:start + c].tolist())]
                start += c
            self.assertEqual(got, sorted(pairs))

    def test_mapped_equals_one_call_and_gradcheck(self):
        coords = random_coords(40, 3, 3, 2)
        feats = torch.randn(coords.shape[0], 3, dtype=torch.float64, requires_grad=True)
        weight = torch.randn(27, 3, 2, dtype=torch.float64, requires_grad=True)
        oc, ii, oi, cnt = ops().build_kernel_map(coords, 3, 1, 1, False, None)
        a = ops().sparse_conv3d_mapped(feats, weight, ii, oi, cnt, oc.shape[0])
        b, _ = ops().sparse_conv3d(feats, coords, weight, 3, 1, 1, False, None)
        self.assertTrue(torch.equal(a, b))
        self.assertTrue(torch.autograd.gradcheck(
            lambda f, w: ops().sparse_conv3d_mapped(f, w, ii, oi, cnt, oc.shape[0]), (feats, weight)))
        coarse = ops().build_kernel_map(coords, 1, 2, 1, False, None)[0]
        cf = torch.randn(coarse.shape[0], 3, dtype=torch.float64, requires_grad=True)
        w2 = torch.randn(8, 3, 2, dtype=torch.float64, requires_grad=True)
        self.assertTrue(torch.autograd.gradcheck(
            lambda f, w: ops().sparse_conv3d(f, coarse, w, 2, 2, 1, True, coords)[0], (cf, w2)))

    def test_torchscript_and_threads(self):
        @torch.jit.script
        def conv(feats: torch.Tensor, coords: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
            return torch.ops.limoe.sparse_conv3d(feats, coords, weight, 3, 1, 1, False, None)[0]

        coords = random_coords(20000, 25, 25, 2)
        feats = torch.randn(coords.shape[0], 16)
        weight = torch.randn(27, 16, 16)
        before = torch.get_num_threads()
        try:
            torch.set_num_threads(1)
            one = conv(feats, coords, weight)
            torch.set_num_threads(2)
            two = conv(feats, coords, weight)
        finally:
            torch.set_num_threads(before)
        self.assertTrue(torch.equal(one, two))
        self.assertTrue(torch.equal(one, ops().sparse_conv3d(feats, coords, weight, 3, 1, 1, False, None)[0]))


if __name__ == "__main__":
    result = unittest.main(argv=[sys.argv[0], "-v"], exit=False).result
    sys.exit(0 if result.wasSuccessful() else 1)

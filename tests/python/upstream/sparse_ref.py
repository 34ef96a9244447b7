"""A torchsparse-v1.4-semantics sparse tensor, sparse Conv3d and point<->voxel ops in plain PyTorch.

Why: mmdet3d's MinkUNet/SPVCNN checkpoints only mean something under torchsparse v1.4's exact
rules (kernel layout, offset order, which coordinates a strided or transposed conv produces), and
torchsparse cannot be installed here. This file re-implements those rules, with sorted int64
coordinate keys + torch.searchsorted instead of torchsparse's hash table. It is a reference, not
a fast kernel: one index_add_ per kernel offset.

Rules, each read in mit-han-lab/torchsparse at tag v1.4.0 (commit 74099d1):
* Coordinates are int [N, 4] = (x, y, z, batch), batch LAST, in units of the finest voxel: a tensor
  at tensor stride s only holds multiples of s (torchsparse/tensor.py, functional/downsample.py).
* Kernel parameter `kernel`: [K^3, Cin, Cout] for K > 1, [Cin, Cout] for K = 1; out = in @ W[k]
  (nn/modules/conv.py: Conv3d.__init__; functional/conv.py: torch.mm(input[in_map], weight[k])).
* Offset list (nn/utils/kernel.py get_kernel_offsets): per axis arange(-K//2 + 1, K//2 + 1) times
  the INPUT tensor stride (dilation is not applied by functional/conv.py in v1.4), so K=3 ->
  {-1,0,1}*s and K=2 -> {0,1}*s. Odd kernel volume: z outer, y, x inner, i.e.
  index = (dz+1)*9 + (dy+1)*3 + (dx+1) (x fastest, "compatible with MinkowskiEngine").
  Even kernel volume: x outer, y, z inner, i.e. index = dx*4 + dy*2 + dz (z fastest).
* A non-transposed conv gathers in[c_out + offset_k] @ W[k] into out[c_out]
  (functional/conv.py: queries = sphash(out_coords, offsets), looked up among the input coords).
  Stride 1 keeps the input coordinates (submanifold). Kernel 2 / stride 2 (stride equal to the
  kernel, the only strided case used): out coords = unique(c // (2s) * (2s)) over the input
  coords, ordered by (batch, x, y, z) (functional/downsample.py), output stride 2s.
* A transposed conv at input stride 2s reuses the kernel map cached by the strided conv that
  went from stride s to 2s (key = (s, kernel, stride, dilation)), swaps its in/out roles, and
  outputs on the coordinates first seen at stride s (cmaps[s]) (functional/conv.py, else branch).
* K=1, stride 1 is a plain matmul on the features (functional/conv.py).
* BatchNorm = torch.nn.BatchNorm1d on the feature rows (nn/modules/norm.py).
* Trilinear devoxelize (functional/devoxelize.py calc_ti_weights): a point p (float coords) reads
  the 8 voxels floor(p/s)*s + {0,1}^3 * s, in the K=2 offset order above, weights = products of
  (pc - p) / (p - pf) per axis divided by s^3, zero for missing voxels, then divided by
  (sum + 1e-8). Voxelize (functional/voxelize.py) = mean of the point rows per voxel, each row
  divided by the count before summing.
"""
from typing import Dict, List, Optional, Tuple

import torch
from torch import nn

# int64 key = batch << 54 | (x + OFF) << 36 | (y + OFF) << 18 | (z + OFF): 18 bits per axis.
_BITS = 18
_OFF = 1 << (_BITS - 1)


def coord_keys(coords: torch.Tensor) -> torch.Tensor:
    """[N, 4] int (x, y, z, b) -> [N] int64 keys whose order is (b, x, y, z) lexicographic."""
    c = coords.long()
    xyz = c[:, :3] + _OFF
    if c.numel() and (int(xyz.min()) < 0 or int(xyz.max()) >= (1 << _BITS) or int(c[:, 3].min()) < 0
                      or int(c[:, 3].max()) >= 512):
        raise ValueError("coordinates out of the key range (|x|,|y|,|z| < 131072, 0 <= batch < 512)")
    return (c[:, 3] << (3 * _BITS)) | (xyz[:, 0] << (2 * _BITS)) | (xyz[:, 1] << _BITS) | xyz[:, 2]


class KeyIndex:
    """Sorted keys of a coordinate set: query(keys) -> row index in that set, or -1."""

    def __init__(self, coords: torch.Tensor):
        keys = coord_keys(coords)
        self.sorted, self.perm = torch.sort(keys)
        if self.sorted.numel() > 1 and bool((self.sorted[1:] == self.sorted[:-1]).any()):
            raise ValueError("duplicate coordinates in a sparse tensor")

    def query(self, keys: torch.Tensor) -> torch.Tensor:
        if self.sorted.numel() == 0:
            return torch.full_like(keys, -1)
        pos = torch.searchsorted(self.sorted, keys).clamp_(max=self.sorted.numel() - 1)
        hit = self.sorted[pos] == keys
        return torch.where(hit, self.perm[pos], torch.full_like(keys, -1))


def kernel_offsets(kernel_size: int, tensor_stride: int) -> torch.Tensor:
    """[K^3, 3] int64 offsets in torchsparse v1.4 order (see the module docstring)."""
    axis = [d * tensor_stride for d in range(-kernel_size // 2 + 1, kernel_size // 2 + 1)]
    if kernel_size ** 3 % 2 == 1:
        offs = [[x, y, z] for z in axis for y in axis for x in axis]
    else:
        offs = [[x, y, z] for x in axis for y in axis for z in axis]
    return torch.tensor(offs, dtype=torch.long)


class KernelMap:
    """Per kernel offset k: (in_rows[k], out_rows[k]) with out[out_rows] += in[in_rows] @ W[k]."""

    def __init__(self, pairs: List[Tuple[torch.Tensor, torch.Tensor]], n_in: int, n_out: int):
        self.pairs, self.n_in, self.n_out = pairs, n_in, n_out


class SpatialCache:
    """Shared by every tensor derived from one input, like torchsparse's cmaps/kmaps dicts."""

    def __init__(self):
        self.cmaps: Dict[int, torch.Tensor] = {}      # tensor stride -> coords first seen there
        self.kmaps: Dict[tuple, KernelMap] = {}       # (in stride, kernel, stride, dilation)
        self.indices: Dict[int, KeyIndex] = {}        # tensor stride -> KeyIndex of cmaps[stride]

    def index(self, stride: int, coords: torch.Tensor) -> KeyIndex:
        """KeyIndex of `coords`, memoised when they are the coordinates registered at `stride`."""
        if self.cmaps.get(stride) is coords:
            if stride not in self.indices:
                self.indices[stride] = KeyIndex(coords)
            return self.indices[stride]
        return KeyIndex(coords)


class SparseTensor:
    """feats [N, C] float, coords [N, 4] int (x, y, z, b), isotropic tensor stride."""

    def __init__(self, feats: torch.Tensor, coords: torch.Tensor, stride: int = 1,
                 cache: Optional[SpatialCache] = None):
        self.feats = feats
        self.coords = coords
        self.stride = int(stride)
        self.cache = cache if cache is not None else SpatialCache()

    @property
    def F(self) -> torch.Tensor:
        return self.feats

    @property
    def C(self) -> torch.Tensor:
        return self.coords

    def replace(self, feats: torch.Tensor) -> "SparseTensor":
        return SparseTensor(feats, self.coords, self.stride, self.cache)

    def __add__(self, other: "SparseTensor") -> "SparseTensor":
        return self.replace(self.feats + other.feats)


def cat(tensors: List[SparseTensor]) -> SparseTensor:
    """Feature concat in list order on the first tensor's coordinates (torchsparse.cat)."""
    return tensors[0].replace(torch.cat([t.feats for t in tensors], dim=1))


def downsample_coords(coords: torch.Tensor, stride: int, kernel_size: int,
                      tensor_stride: int) -> torch.Tensor:
    if stride not in (1, kernel_size):
        raise NotImplementedError("only stride 1 or stride == kernel (torchsparse's simple branch)")
    step = stride * tensor_stride
    out = coords.clone()
    out[:, :3] = torch.div(coords[:, :3], step, rounding_mode="floor") * step
    keys = torch.unique(coord_keys(out))           # sorted = (b, x, y, z) order, as torchsparse
    return _keys_to_coords(keys).to(coords.dtype)


def _keys_to_coords(keys: torch.Tensor) -> torch.Tensor:
    mask = (1 << _BITS) - 1
    x = ((keys >> (2 * _BITS)) & mask) - _OFF
    y = ((keys >> _BITS) & mask) - _OFF
    z = (keys & mask) - _OFF
    b = keys >> (3 * _BITS)
    return torch.stack([x, y, z, b], dim=1)


def build_kernel_map(x: SparseTensor, kernel_size: int, stride: int) -> Tuple[KernelMap, torch.Tensor]:
    offsets = kernel_offsets(kernel_size, x.stride)
    in_index = x.cache.index(x.stride, x.coords)
    out_coords = x.coords if stride == 1 else downsample_coords(x.coords, stride, kernel_size, x.stride)
    base = out_coords.long()
    pairs = []
    for k in range(offsets.shape[0]):
        q = base.clone()
        q[:, :3] += offsets[k]
        found = in_index.query(coord_keys(q))
        out_rows = torch.nonzero(found >= 0).squeeze(1)
        pairs.append((found[out_rows], out_rows))
    return KernelMap(pairs, x.coords.shape[0], out_coords.shape[0]), out_coords


def _gather_scatter(feats: torch.Tensor, kmap: KernelMap, kernel: torch.Tensor, transposed: bool,
                    bias: Optional[torch.Tensor]) -> torch.Tensor:
    """sum_k W_k over the kernel map's pairs: rows in -> out, or out -> in when transposed."""
    out = feats.new_zeros(kmap.n_in if transposed else kmap.n_out, kernel.shape[-1])
    for k, (in_rows, out_rows) in enumerate(kmap.pairs):
        if in_rows.numel():
            src, dst = (out_rows, in_rows) if transposed else (in_rows, out_rows)
            out.index_add_(0, dst, feats[src].mm(kernel[k]))
    return out if bias is None else out + bias


def conv3d(x: SparseTensor, kernel: torch.Tensor, kernel_size: int, stride: int = 1,
           dilation: int = 1, transposed: bool = False,
           bias: Optional[torch.Tensor] = None) -> SparseTensor:
    cache = x.cache
    if kernel_size == 1 and stride == 1 and dilation == 1:
        feats = x.feats.matmul(kernel)
        if bias is not None:
            feats = feats + bias
        out = SparseTensor(feats, x.coords, x.stride, cache)
    elif not transposed:
        key = (x.stride, kernel_size, stride, dilation)
        if key not in cache.kmaps:
            kmap, out_coords = build_kernel_map(x, kernel_size, stride)
            cache.kmaps[key] = kmap
            cache.kmaps[key].out_coords = out_coords
        kmap = cache.kmaps[key]
        coords = x.coords if stride == 1 else kmap.out_coords
        out = SparseTensor(_gather_scatter(x.feats, kmap, kernel, False, bias), coords, x.stride * stride, cache)
    else:
        fine = x.stride // stride
        kmap = cache.kmaps[(fine, kernel_size, stride, dilation)]
        out = SparseTensor(_gather_scatter(x.feats, kmap, kernel, True, bias), cache.cmaps[fine], fine, cache)
    cache.cmaps.setdefault(out.stride, out.coords)
    return out


class Conv3d(nn.Module):
    """torchsparse.nn.Conv3d v1.4: parameter `kernel` ([K^3, Cin, Cout] or [Cin, Cout])."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int = 3, stride: int = 1,
                 dilation: int = 1, bias: bool = False, transposed: bool = False):
        super().__init__()
        self.in_channels, self.out_channels = in_channels, out_channels
        self.kernel_size, self.stride, self.dilation = int(kernel_size), int(stride), int(dilation)
        self.transposed = transposed
        volume = self.kernel_size ** 3
        shape = (volume, in_channels, out_channels) if volume > 1 else (in_channels, out_channels)
        self.kernel = nn.Parameter(torch.zeros(shape))
        if bias:
            self.bias = nn.Parameter(torch.zeros(out_channels))
        else:
            self.register_parameter("bias", None)
        std = 1.0 / ((out_channels if transposed else in_channels) * volume) ** 0.5
        nn.init.uniform_(self.kernel, -std, std)

    def forward(self, x: SparseTensor) -> SparseTensor:
        return conv3d(x, self.kernel, self.kernel_size, self.stride, self.dilation,
                      self.transposed, self.bias)


class BatchNorm(nn.BatchNorm1d):
    """torchsparse.nn.BatchNorm: BatchNorm1d over the feature rows."""

    def forward(self, x: SparseTensor) -> SparseTensor:
        return x.replace(super().forward(x.feats))


class ReLU(nn.ReLU):
    def forward(self, x: SparseTensor) -> SparseTensor:
        return x.replace(torch.relu(x.feats))


# ---- point <-> voxel (torchsparse functional/devoxelize.py, voxelize.py; used by SPVCNN) ----

def trilinear_neighbors(point_coords: torch.Tensor, voxels: SparseTensor
                        ) -> Tuple[torch.Tensor, torch.Tensor]:
    """point_coords [N, 4] float (x, y, z, b) -> (idx [N, 8] int64 or -1, weights [N, 8] float)."""
    s = voxels.stride
    base = torch.floor(point_coords[:, :3] / s).long() * s
    b = point_coords[:, 3].long().unsqueeze(1)
    offsets = kernel_offsets(2, s)                                   # x outer, z inner
    index = voxels.cache.index(s, voxels.coords)
    idx = torch.stack([index.query(coord_keys(torch.cat([base + offsets[k], b], 1)))
                       for k in range(8)], dim=1)
    p = point_coords[:, :3]
    pf = torch.floor(p / s) * s if s != 1 else torch.floor(p)
    pc = pf + s
    lo, hi = p - pf, pc - p                                          # weight for high / low corner
    ws = []
    for k in range(8):
        dx, dy, dz = (k >> 2) & 1, (k >> 1) & 1, k & 1
        w = (lo[:, 0] if dx else hi[:, 0]) * (lo[:, 1] if dy else hi[:, 1])
        w = w * (lo[:, 2] if dz else hi[:, 2])
        ws.append(w)
    w = torch.stack(ws, dim=1)
    if s != 1:
        w = w / float(s ** 3)
    w = torch.where(idx < 0, torch.zeros_like(w), w)
    w = w / (w.sum(dim=1, keepdim=True) + 1e-8)
    return idx, w


def devoxelize(feats: torch.Tensor, idx: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    out = feats.new_zeros(idx.shape[0], feats.shape[1])
    for k in range(idx.shape[1]):
        ok = idx[:, k] >= 0
        rows = torch.nonzero(ok).squeeze(1)
        out[rows] += weights[rows, k:k + 1] * feats[idx[rows, k]]
    return out


def voxel_rows(point_coords: torch.Tensor, voxels: SparseTensor) -> torch.Tensor:
    """Row of the voxel (at the tensor's stride) holding each point, or -1."""
    s = voxels.stride
    base = torch.floor(point_coords[:, :3] / s).long() * s
    q = torch.cat([base, point_coords[:, 3:4].long()], dim=1)
    return voxels.cache.index(s, voxels.coords).query(coord_keys(q))


def voxelize_mean(point_feats: torch.Tensor, rows: torch.Tensor, n_voxels: int) -> torch.Tensor:
    ok = rows >= 0
    counts = torch.bincount(rows[ok], minlength=n_voxels)
    out = point_feats.new_zeros(n_voxels, point_feats.shape[1])
    r = rows[ok]
    out.index_add_(0, r, point_feats[ok] / counts[r].unsqueeze(1).to(point_feats.dtype))
    return out

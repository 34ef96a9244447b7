"""mmdet3d v1.4 `MinkUNet` segmentor (torchsparse backend, MinkUNet-34 w32) + its test-time
voxelization, rebuilt so that state_dict keys, order and shapes equal upstream's checkpoints.

Why: the C++ MinkUNet-34 must reproduce upstream logits after importing an mmdet3d checkpoint;
this module is the independent side of that comparison. Read in open-mmlab/mmdetection3d v1.4.0:
* mmdet3d/models/backbones/minkunet_backbone.py (MinkUNetBackbone: conv_input, encoder[i] =
  Sequential(k2s2 ConvModule, blocks...), decoder[i] = ModuleList([transposed ConvModule,
  Sequential(blocks...)]), decoder input = cat(upsampled, skip) in that order);
* mmdet3d/models/layers/torchsparse_block.py (TorchSparseConvModule.net = Sequential(conv, BN,
  ReLU); TorchSparseBasicBlock.net = Sequential(conv3, BN, ReLU, conv3, BN), downsample =
  Identity or Sequential(conv1, BN) when Cin != Cout, then ReLU(net + downsample));
* mmdet3d/models/layers/torchsparse/torchsparse_wrapper.py ('TorchSparseBN' = torchsparse
  BatchNorm = BatchNorm1d; mmcv build_norm_layer default eps 1e-5, momentum 0.1);
* mmdet3d/models/decode_heads/minkunet_head.py + decode_head.py (conv_seg = nn.Linear(96, C);
  dropout_ratio 0 -> no dropout; predict gathers voxel logits by point2voxel_map);
* mmdet3d/models/segmentors/encoder_decoder.py (children order: backbone, decode_head);
* mmdet3d/models/data_preprocessors/data_preprocessor.py voxelize(), voxel_type 'minkunet',
  ravel_hash, sparse_quantize; configs/_base_/models/minkunet.py (0.05 m voxels, batch_first=False
  so coords are (x, y, z, batch)); configs/minkunet/minkunet34_w32_torchsparse_8xb2-laser-polar-
  mix-3x_semantickitti.py (encoder_blocks [2, 3, 4, 6], max_voxels None).
"""
from typing import List, Tuple

import numpy as np
import torch
from torch import nn

from . import sparse_ref as sp

VOXEL_SIZE = 0.05


class TorchSparseConvModule(nn.Module):
    def __init__(self, cin: int, cout: int, kernel_size: int, stride: int = 1,
                 transposed: bool = False, act: bool = True):
        super().__init__()
        layers = [sp.Conv3d(cin, cout, kernel_size, stride, 1, False, transposed), sp.BatchNorm(cout)]
        if act:
            layers.append(sp.ReLU(inplace=True))
        self.net = nn.Sequential(*layers)

    def forward(self, x):
        return self.net(x)


class TorchSparseBasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.net = nn.Sequential(sp.Conv3d(cin, cout, 3), sp.BatchNorm(cout), sp.ReLU(inplace=True),
                                 sp.Conv3d(cout, cout, 3), sp.BatchNorm(cout))
        if cin == cout:
            self.downsample = nn.Identity()
        else:
            self.downsample = nn.Sequential(sp.Conv3d(cin, cout, 1), sp.BatchNorm(cout))
        self.relu = sp.ReLU(inplace=True)

    def forward(self, x):
        return self.relu(self.net(x) + self.downsample(x))


class MinkUNetBackbone(nn.Module):
    def __init__(self, in_channels: int = 4, base_channels: int = 32,
                 encoder_channels=(32, 64, 128, 256), encoder_blocks=(2, 3, 4, 6),
                 decoder_channels=(256, 128, 96, 96), decoder_blocks=(2, 2, 2, 2)):
        super().__init__()
        enc = [base_channels] + list(encoder_channels)
        dec = [enc[-1]] + list(decoder_channels)
        self.num_stages = len(encoder_channels)
        self.conv_input = nn.Sequential(TorchSparseConvModule(in_channels, base_channels, 3),
                                        TorchSparseConvModule(base_channels, base_channels, 3))
        self.encoder = nn.ModuleList()
        self.decoder = nn.ModuleList()
        for i in range(self.num_stages):
            layer = [TorchSparseConvModule(enc[i], enc[i], 2, stride=2)]
            for j in range(encoder_blocks[i]):
                layer.append(TorchSparseBasicBlock(enc[i] if j == 0 else enc[i + 1], enc[i + 1]))
            self.encoder.append(nn.Sequential(*layer))
            up = TorchSparseConvModule(dec[i], dec[i + 1], 2, stride=2, transposed=True)
            blocks = [TorchSparseBasicBlock(dec[i + 1] + enc[-2 - i] if j == 0 else dec[i + 1],
                                            dec[i + 1]) for j in range(decoder_blocks[i])]
            self.decoder.append(nn.ModuleList([up, nn.Sequential(*blocks)]))

    def forward_sparse(self, x: sp.SparseTensor) -> sp.SparseTensor:
        x = self.conv_input(x)
        laterals = [x]
        for layer in self.encoder:
            x = layer(x)
            laterals.append(x)
        laterals = laterals[:-1][::-1]
        for i, (up, blocks) in enumerate(self.decoder):
            x = sp.cat([up(x), laterals[i]])          # [upsampled, skip]
            x = blocks(x)
        return x

    def forward(self, voxel_features: torch.Tensor, coors: torch.Tensor) -> torch.Tensor:
        return self.forward_sparse(sp.SparseTensor(voxel_features, coors)).feats


class MinkUNetHead(nn.Module):
    def __init__(self, channels: int = 96, num_classes: int = 19):
        super().__init__()
        self.conv_seg = nn.Linear(channels, num_classes)

    def forward(self, x):
        return self.conv_seg(x)


class MinkUNet(nn.Module):
    """Children registered in mmdet3d's order (EncoderDecoder3D: backbone, then decode_head)."""

    def __init__(self, num_classes: int = 19, backbone: nn.Module = None):
        super().__init__()
        self.backbone = backbone if backbone is not None else MinkUNetBackbone()
        self.decode_head = MinkUNetHead(96, num_classes)

    def forward(self, voxel_features, coors):
        return self.decode_head(self.backbone(voxel_features, coors))


def ravel_hash(x: np.ndarray) -> np.ndarray:
    """mmdet3d ravel_hash: x-major mixed-radix uint64 key of (x, y, z) after subtracting the min."""
    x = (x - x.min(axis=0)).astype(np.uint64)
    xmax = x.max(axis=0).astype(np.uint64) + np.uint64(1)
    h = np.zeros(x.shape[0], dtype=np.uint64)
    for k in range(x.shape[1] - 1):
        h += x[:, k]
        h *= xmax[k + 1]
    h += x[:, -1]
    return h


def voxelize_minkunet(points: torch.Tensor, voxel_size: float = VOXEL_SIZE
                      ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """points [N, D] float32 -> (voxel feats [M, D], coords [M, 4] int32 (x, y, z, 0),
    point2voxel [N] int64), exactly as Det3DDataPreprocessor.voxelize(voxel_type='minkunet') at test
    time: c = round(p / float32(voxel)) in float32 (round half to even), minus the per-axis min;
    voxels = np.unique of the ravel hash (so voxels come sorted by (x, y, z)); each voxel keeps the
    FIRST point (input order) that falls in it, with all its raw channels as the feature."""
    vs = points.new_tensor([voxel_size] * 3)                  # float32, as points.new_tensor
    coords = torch.round(points[:, :3] / vs).int()
    coords -= coords.min(0)[0]
    _, inds, inverse = np.unique(ravel_hash(coords.numpy()), return_index=True, return_inverse=True)
    inds = torch.from_numpy(inds)
    vox_coords = torch.nn.functional.pad(coords[inds], (0, 1), mode="constant", value=0)
    return points[inds], vox_coords, torch.from_numpy(inverse.reshape(-1)).long()


@torch.no_grad()
def forward_points(model: nn.Module, points: torch.Tensor) -> torch.Tensor:
    """points [N, 4] float32 (x, y, z, intensity) -> per-point logits [N, C] (eval mode)."""
    model.eval()
    feats, coords, p2v = voxelize_minkunet(points.float())
    voxel_logits = model(feats, coords)
    return voxel_logits[p2v]


def build(dataset: str) -> MinkUNet:
    return MinkUNet(num_classes={"semantickitti": 19, "nuscenes": 16}[dataset])

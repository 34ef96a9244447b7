"""mmdet3d v1.4 `SPVCNN` (MinkUNet segmentor with SPVCNNBackbone, w32) in plain PyTorch.

Why: reference logits for the C++ SPVCNN after importing an mmdet3d SPVCNN checkpoint. Read in
open-mmlab/mmdetection3d v1.4.0 mmdet3d/models/backbones/spvcnn_backone.py (sic) and
configs/_base_/models/spvcnn.py:
* same MinkUNetBackbone modules (configs/_base_/models/spvcnn.py keeps encoder_blocks [2,2,2,2];
  the "34" variant here uses [2,3,4,6] like minkunet34, see make_reference), plus
  point_transforms = 3 x Sequential(Linear(+bias), BatchNorm1d (eps 1e-5), ReLU):
  32->256, 256->128, 128->96 (channels taken from the lists after MinkUNetBackbone inserted
  base/encoder entries into them), and Dropout(0.3) (identity in eval);
* the "points" are the unique input voxels: PointTensor(voxel feats, voxel coords as float);
  initial_voxelize re-voxelizes them on floor(coords) (a no-op set-wise);
* flow: stem -> z0 = devox(stem) (no MLP) -> stem := voxelize(z0); enc1..enc4;
  z1 = devox(enc4) + T0(z0) -> enc4 := voxelize(z1); dec1, dec2;
  z2 = devox(dec2) + T1(z1) -> dec2 := voxelize(z2); dec3, dec4; out = devox(dec4) + T2(z2);
* devox = trilinear over the 8 voxels at that tensor stride (sparse_ref.trilinear_neighbors),
  voxelize = per-voxel mean (sparse_ref.voxelize_mean); the head then runs per point (= per
  input voxel) and point logits are gathered through point2voxel_map as for MinkUNet.
"""
import torch
from torch import nn

from . import sparse_ref as sp
from .mmdet3d_minkunet import MinkUNetBackbone, MinkUNetHead, voxelize_minkunet


class SPVCNNBackbone(MinkUNetBackbone):
    def __init__(self, in_channels: int = 4, base_channels: int = 32,
                 encoder_channels=(32, 64, 128, 256), encoder_blocks=(2, 3, 4, 6),
                 decoder_channels=(256, 128, 96, 96), decoder_blocks=(2, 2, 2, 2),
                 drop_ratio: float = 0.3):
        super().__init__(in_channels, base_channels, encoder_channels, encoder_blocks,
                         decoder_channels, decoder_blocks)
        dec = [encoder_channels[-1]] + list(decoder_channels)
        self.point_transforms = nn.ModuleList([
            nn.Sequential(nn.Linear(base_channels, encoder_channels[-1]),
                          nn.BatchNorm1d(encoder_channels[-1]), nn.ReLU(True)),
            nn.Sequential(nn.Linear(encoder_channels[-1], dec[2]), nn.BatchNorm1d(dec[2]), nn.ReLU(True)),
            nn.Sequential(nn.Linear(dec[2], dec[4]), nn.BatchNorm1d(dec[4]), nn.ReLU(True)),
        ])
        self.dropout = nn.Dropout(drop_ratio, True)

    @staticmethod
    def _initial_voxelize(feats: torch.Tensor, pcoords: torch.Tensor) -> sp.SparseTensor:
        """Mean of the points per floor(coords) voxel (torchsparse-style initial_voxelize)."""
        fl = torch.floor(pcoords).long()
        keys = sp.coord_keys(fl)
        uniq, rows = torch.unique(keys, return_inverse=True)
        n = uniq.numel()
        vcoords = torch.round(sp.voxelize_mean(fl.float(), rows, n)).int()
        vfeats = sp.voxelize_mean(feats, rows, n)
        x = sp.SparseTensor(vfeats, vcoords, 1)
        x.cache.cmaps.setdefault(1, vcoords)
        return x

    def _devox(self, voxels: sp.SparseTensor, state: dict) -> torch.Tensor:
        s = voxels.stride
        if s not in state["tri"]:
            state["tri"][s] = sp.trilinear_neighbors(state["coords"], voxels)
        idx, w = state["tri"][s]
        return sp.devoxelize(voxels.feats, idx, w)

    def _vox(self, voxels: sp.SparseTensor, point_feats: torch.Tensor, state: dict) -> sp.SparseTensor:
        s = voxels.stride
        if s not in state["rows"]:
            state["rows"][s] = sp.voxel_rows(state["coords"], voxels)
        return voxels.replace(sp.voxelize_mean(point_feats, state["rows"][s], voxels.coords.shape[0]))

    def forward(self, voxel_features: torch.Tensor, coors: torch.Tensor) -> torch.Tensor:
        state = {"coords": coors.float(), "tri": {}, "rows": {}}
        x = self._initial_voxelize(voxel_features, state["coords"])
        x = self.conv_input(x)
        z = self._devox(x, state)
        x = self._vox(x, z, state)
        laterals = [x]
        for layer in self.encoder:
            x = layer(x)
            laterals.append(x)
        laterals = laterals[:-1][::-1]
        z = self._devox(x, state) + self.point_transforms[0](z)
        x = self._vox(x, z, state)
        x = x.replace(self.dropout(x.feats))
        for i, (up, blocks) in enumerate(self.decoder):
            x = blocks(sp.cat([up(x), laterals[i]]))
            if i == 1:
                z = self._devox(x, state) + self.point_transforms[1](z)
                x = self._vox(x, z, state)
                x = x.replace(self.dropout(x.feats))
        return self._devox(x, state) + self.point_transforms[2](z)


class SPVCNN(nn.Module):
    def __init__(self, num_classes: int = 19):
        super().__init__()
        self.backbone = SPVCNNBackbone()
        self.decode_head = MinkUNetHead(96, num_classes)

    def forward(self, voxel_features, coors):
        return self.decode_head(self.backbone(voxel_features, coors))


@torch.no_grad()
def forward_points(model: nn.Module, points: torch.Tensor) -> torch.Tensor:
    """points [N, 4] float32 -> per-point logits [N, C]; same voxelization as MinkUNet."""
    model.eval()
    feats, coords, p2v = voxelize_minkunet(points.float())
    return model(feats, coords)[p2v]


def build(dataset: str) -> SPVCNN:
    return SPVCNN(num_classes={"semantickitti": 19, "nuscenes": 16}[dataset])

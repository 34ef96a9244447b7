"""Key layout of the official LiMoE (= SuperFlow) stage-1 checkpoints for MinkUNet-34 / SPVCNN.

Why: those checkpoints name the same tensors differently from mmdet3d, and the C++ importer must
accept both. Read in Xiangxu-0103/LiMoE: limoe/models/backbones/minkunet.py (conv0 =
Sequential(2 x TorchsparseConvModule), conv1..conv4 = k2s2 ConvModules, block1..block4, conv5..conv8
= transposed ConvModules, block5..block8; TorchsparseConvModule = {conv, norm, relu};
TorchsparseBasicBlock = {conv1, norm1, conv2, norm2, relu, downsample}; downsample =
TorchsparseConvModule(k=1, activate=False) -> {conv, norm}), limoe/models/backbones/spvcnn.py
(same + point_transforms, identical to mmdet3d's), limoe/models/selfsup/slidr.py (SLidR children:
backbone_2d, head_2d, backbone_3d, head_3d) and configs/_base_/models/slidr_*.py (head_3d =
LinearHead 96 -> 64; bn_momentum 0.05, eps default 1e-5). The stage-1 state_dict therefore holds
backbone_2d.encoder.* (frozen DINOv2), head_2d.head.0.{weight,bias} (1x1 conv 768 -> 64),
backbone_3d.* (below) and head_3d.conv_seg.{weight,bias} ([64, 96], [64]) in that order.
SuperFlow's downstream config loads it with prefix 'backbone_3d.'.
Tensors are identical; only names differ (same order inside the backbone).
"""
import re
from collections import OrderedDict

PREFIX = "backbone_3d."


def _rename_block_part(rest: str) -> str:
    """mmdet3d TorchSparseBasicBlock sub-key -> LiMoE TorchsparseBasicBlock sub-key."""
    table = {"net.0.": "conv1.", "net.1.": "norm1.", "net.3.": "conv2.", "net.4.": "norm2.",
             "downsample.0.": "downsample.conv.", "downsample.1.": "downsample.norm."}
    for a, b in table.items():
        if rest.startswith(a):
            return b + rest[len(a):]
    raise KeyError(rest)


def _rename_conv_module(rest: str) -> str:
    table = {"net.0.": "conv.", "net.1.": "norm."}
    for a, b in table.items():
        if rest.startswith(a):
            return b + rest[len(a):]
    raise KeyError(rest)


def rename_key(key: str, num_stages: int = 4) -> str:
    """One mmdet3d backbone key ('backbone.' prefix optional) -> LiMoE stage-1 key with prefix."""
    k = key[len("backbone."):] if key.startswith("backbone.") else key
    m = re.match(r"conv_input\.(\d+)\.(.*)", k)
    if m:
        return f"{PREFIX}conv0.{m.group(1)}.{_rename_conv_module(m.group(2))}"
    m = re.match(r"encoder\.(\d+)\.(\d+)\.(.*)", k)
    if m:
        i, j, rest = int(m.group(1)), int(m.group(2)), m.group(3)
        if j == 0:
            return f"{PREFIX}conv{i + 1}.{_rename_conv_module(rest)}"
        return f"{PREFIX}block{i + 1}.{j - 1}.{_rename_block_part(rest)}"
    m = re.match(r"decoder\.(\d+)\.0\.(.*)", k)
    if m:
        return f"{PREFIX}conv{num_stages + 1 + int(m.group(1))}.{_rename_conv_module(m.group(2))}"
    m = re.match(r"decoder\.(\d+)\.1\.(\d+)\.(.*)", k)
    if m:
        return f"{PREFIX}block{num_stages + 1 + int(m.group(1))}.{m.group(2)}.{_rename_block_part(m.group(3))}"
    if k.startswith("point_transforms."):
        return PREFIX + k
    raise KeyError(key)


def rename_backbone(state_dict) -> "OrderedDict":
    """mmdet3d MinkUNet/SPVCNN state_dict -> LiMoE stage-1 backbone_3d.* entries (head dropped)."""
    out = OrderedDict()
    for k, v in state_dict.items():
        if k.startswith("backbone."):
            out[rename_key(k)] = v
    return out


def stage1_state_dict(state_dict, head_3d=None, head_2d=None) -> "OrderedDict":
    """[head_2d.head.0.* if given as (weight [64, 768, 1, 1], bias [64])] + backbone_3d.* +
    [head_3d.conv_seg.* if given as (weight [64, 96], bias [64])], in the SLidR child order
    (backbone_2d.*, the frozen DINOv2, would come first in a real file; it is never written here)."""
    out = OrderedDict()
    if head_2d is not None:
        out["head_2d.head.0.weight"], out["head_2d.head.0.bias"] = head_2d
    out.update(rename_backbone(state_dict))
    if head_3d is not None:
        out["head_3d.conv_seg.weight"], out["head_3d.conv_seg.bias"] = head_3d
    return out

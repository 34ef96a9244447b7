"""Independent pure-PyTorch references of upstream LiDAR segmentors (mmdet3d v1.4 MinkUNet/SPVCNN
with torchsparse v1.4 semantics, official FRNet), used to prove that the C++ nets reproduce
upstream logits after importing upstream checkpoints (issue 13).

Written from the public upstream sources (read, not copied); nothing here imports upstream code.
Run from tests/python:  /usr/bin/python3 -m upstream.make_reference --help
"""

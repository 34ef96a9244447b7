"""Reference values of FRNet's frustum-head CE and boundary loss for tests/stages/test_losses.cc.

Written from the formulas of docs/upstream.md 2.4 / 2.5 (mmdet's CrossEntropyLoss with
avg_non_ignore=False; FRNet's BoundaryLoss with the ignore label one-hot encoded as a class), not
from this project's C++ code. The inputs are closed-form so that the C++ test rebuilds them exactly.
Run once with Debian's torch and paste the printed numbers into the test:
    /usr/bin/python3 tests/stages/reference/frnet_range_losses.py
"""
import math

import torch
import torch.nn.functional as F

B, C, H, W = 2, 3, 3, 4
IGNORE = C  # this project's ignore index: outside the C predicted classes


def inputs():
    n = B * C * H * W
    logits = torch.tensor([2.0 * math.sin(0.7 * (i + 1)) for i in range(n)], dtype=torch.float64)
    logits = logits.reshape(B, C, H, W)
    labels = torch.tensor([(i * 5 + i // 4) % (C + 1) for i in range(B * H * W)]).reshape(B, H, W)
    return logits, labels


def ce_all_pixels(logits, labels, weight=None):
    # mmdet: per-element CE (ignored elements give 0, weighted by w_y), then the plain mean over
    # every element, ignored ones included, weights not in the denominator.
    per = F.cross_entropy(logits, labels, weight=weight, ignore_index=IGNORE, reduction="none")
    return per.mean().item()


def boundary_unlabelled_as_class(logits, labels):
    p = F.softmax(logits, dim=1)
    y = F.one_hot(labels, C + 1).permute(0, 3, 1, 2).to(p.dtype)[:, :C]  # the C predicted channels

    def bmap(x):
        return F.max_pool2d(1 - x, kernel_size=3, stride=1, padding=1) - (1 - x)

    pb, yb = bmap(p).flatten(2), bmap(y).flatten(2)
    prec = (pb * yb).sum(2) / (pb.sum(2) + 1e-7)
    rec = (pb * yb).sum(2) / (yb.sum(2) + 1e-7)
    bf1 = 2 * prec * rec / (prec + rec + 1e-7)
    return (1 - bf1).mean().item()


if __name__ == "__main__":
    x, y = inputs()
    print("ignored pixels:", int((y == IGNORE).sum()), "of", y.numel())
    print("ce_all_pixels          %.15g" % ce_all_pixels(x, y))
    w = torch.tensor([0.5, 2.0, 1.5], dtype=torch.float64)
    print("ce_all_pixels weighted %.15g" % ce_all_pixels(x, y, w))
    print("boundary as class      %.15g" % boundary_unlabelled_as_class(x, y))

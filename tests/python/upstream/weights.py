"""Seeded random but realistic weights for the reference nets.

Why: no upstream checkpoint can be downloaded, yet the importer test needs weights under which
every layer matters: He-scaled conv/linear weights, non-trivial BN affine parameters, and BN
running statistics that are close to (but deliberately not equal to) the statistics the layer
really sees, so activations neither explode nor vanish through 40+ layers and a wrong running-stat
mapping (mean/var swapped, eps wrong) changes the logits visibly.
"""
from contextlib import contextmanager

import torch
from torch import nn

from . import sparse_ref as sp


def randomize_(model: nn.Module, seed: int) -> None:
    """He-normal weights (fan-in), small random biases, BN gamma in [0.5, 1.5], beta ~ N(0, 0.1),
    running stats mean ~ N(0, 0.1), var in [0.5, 2], num_batches_tracked random."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, m in model.named_modules():
            if isinstance(m, sp.Conv3d):
                fan_in = m.in_channels * (m.kernel_size ** 3 if not m.transposed else 1)
                m.kernel.normal_(0, (2.0 / fan_in) ** 0.5, generator=g)
                if m.bias is not None:
                    m.bias.normal_(0, 0.05, generator=g)
            elif isinstance(m, (nn.Conv2d, nn.Linear)):
                fan_in = m.weight[0].numel()
                m.weight.normal_(0, (2.0 / fan_in) ** 0.5, generator=g)
                if m.bias is not None:
                    m.bias.normal_(0, 0.05, generator=g)
            elif isinstance(m, nn.modules.batchnorm._BatchNorm):
                m.weight.uniform_(0.5, 1.5, generator=g)
                m.bias.normal_(0, 0.1, generator=g)
                m.running_mean.normal_(0, 0.1, generator=g)
                m.running_var.uniform_(0.5, 2.0, generator=g)
                m.num_batches_tracked.fill_(int(torch.randint(1000, 200000, (1,), generator=g)))


@contextmanager
def _calibrating(model: nn.Module, seed: int):
    """While active, each BatchNorm first measures its input, then sets running_mean = batch mean
    + N(0, 0.1) * batch std and running_var = batch var * U(0.7, 1.4), then normalises with those
    (eval formula), so downstream layers are calibrated in the same single pass."""
    g = torch.Generator().manual_seed(seed + 7919)
    handles = []

    def hook(module, inputs):
        x = inputs[0]
        x = x.feats if isinstance(x, sp.SparseTensor) else x
        dims = [0] + list(range(2, x.dim()))
        mean = x.mean(dim=dims)
        var = x.var(dim=dims, unbiased=False)
        noise = torch.randn(mean.shape, generator=g) * 0.1
        module.running_mean.copy_(mean + noise * var.clamp(min=1e-6).sqrt())
        module.running_var.copy_(var.clamp(min=1e-4) * (0.7 + 0.7 * torch.rand(var.shape, generator=g)))

    for m in model.modules():
        if isinstance(m, nn.modules.batchnorm._BatchNorm):
            handles.append(m.register_forward_pre_hook(hook))
    try:
        yield
    finally:
        for h in handles:
            h.remove()


@torch.no_grad()
def calibrate_bn_(model: nn.Module, forward, points: torch.Tensor, seed: int) -> None:
    """Run `forward(model, points)` once in eval mode with BN calibration active."""
    model.eval()
    with _calibrating(model, seed):
        forward(model, points)


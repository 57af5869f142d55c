"""BatchNorm running statistics that follow a test-time stream, without switching the network to train mode.

In train mode a BatchNorm layer normalises with the statistics of the current batch (one frame at test time)
and folds them into its running statistics; the prediction, made later in eval mode, normalises with the
running statistics.  A gradient step taken in train mode therefore fits a different function from the one
that predicts, and with batch 1 the difference is the single frame's statistics.  :func:`follow_stream` keeps
the network in eval mode and only folds each frame's per-channel statistics into the running ones (PyTorch's
update rule, unbiased variance, the layer's ``momentum``) before the layer normalises with them.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import torch
from torch.nn.modules.batchnorm import _BatchNorm


def batchnorm_layers(*nets: torch.nn.Module) -> list[_BatchNorm]:
    return [m for net in nets for m in net.modules() if isinstance(m, _BatchNorm)]


@torch.no_grad()
def _fold_in(layer: _BatchNorm, inputs: tuple[torch.Tensor, ...]) -> None:
    x = inputs[0].detach()
    dims = [0, *range(2, x.dim())]
    m = layer.momentum
    layer.running_mean.mul_(1 - m).add_(x.mean(dims), alpha=m)
    layer.running_var.mul_(1 - m).add_(x.var(dims, unbiased=True), alpha=m)


@contextmanager
def follow_stream(*nets: torch.nn.Module, enabled: bool = True) -> Iterator[None]:
    """While active, every forward pass of ``nets`` updates their BatchNorm running statistics first."""
    handles = [layer.register_forward_pre_hook(_fold_in) for layer in batchnorm_layers(*nets)] if enabled else []
    try:
        yield
    finally:
        for handle in handles:
            handle.remove()


def set_momentum(net: torch.nn.Module, momentum: float) -> None:
    for layer in batchnorm_layers(net):
        layer.momentum = momentum


@torch.no_grad()
def copy_running_stats(source: torch.nn.Module, *targets: torch.nn.Module) -> None:
    """Copy the BatchNorm buffers of ``source`` into same-architecture ``targets`` (weights untouched)."""
    layers = batchnorm_layers(source)
    for target in targets:
        for src, dst in zip(layers, batchnorm_layers(target), strict=True):
            dst.running_mean.copy_(src.running_mean)
            dst.running_var.copy_(src.running_var)
            dst.num_batches_tracked.copy_(src.num_batches_tracked)

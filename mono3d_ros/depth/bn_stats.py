"""BatchNorm running statistics that follow a test-time stream, without switching the network to train mode.

In train mode a BatchNorm layer normalises with the statistics of the current batch (one frame at test time)
and folds them into its running statistics; the prediction, made later in eval mode, normalises with the
running statistics.  A gradient step taken in train mode therefore fits a different function from the one
that predicts, and with batch 1 the difference is the single frame's statistics.  :func:`follow_stream` keeps
the network in eval mode and only folds each frame's per-channel statistics into the running ones before the
layer normalises with them.

The fold is the mixture of the running distribution (weight ``1 - m``) and the frame's (weight ``m``, the
layer's ``momentum``): ``mean <- (1-m) mean + m mean_f``, ``var <- (1-m) var + m var_f + m(1-m)(mean_f -
mean)^2``.  PyTorch's rule (``var <- (1-m) var + m var_f``) averages within-frame variances only; with one frame
per batch it loses the variance between frames and so underestimates the domain's variance, which the source
statistics (batches of several images) do contain.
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
    per_channel = x.transpose(0, 1).reshape(x.shape[1], -1)  # a view for one frame (batch 1)
    m, old_mean, old_var = layer.momentum, layer.running_mean, layer.running_var
    mean = per_channel.mean(1)
    centred = per_channel - mean[:, None]
    var = (centred * centred).sum(1) / max(per_channel.shape[1] - 1, 1)  # ~10x faster than torch.var_mean on CPU
    # new tensors, not in-place updates: an earlier forward of the same step (pose net on two pairs) saved the
    # old ones for its backward pass
    layer.running_var = (1 - m) * old_var + m * var + m * (1 - m) * (mean - old_mean) ** 2
    layer.running_mean = (1 - m) * old_mean + m * mean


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

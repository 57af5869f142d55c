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

With a source prior ``w`` (:func:`remember_source_stats` first) each frame is folded in as the mixture of the
source distribution (weight ``w``) and the frame's: the running statistics then approach ``w`` source plus
``1 - w`` stream, the prior-weighted normalisation of Schneider et al. (NeurIPS 2020), with no extra state.
"""
from __future__ import annotations

from contextlib import contextmanager
from functools import partial
from typing import Iterator

import torch
from torch.nn.modules.batchnorm import _BatchNorm


def batchnorm_layers(*nets: torch.nn.Module) -> list[_BatchNorm]:
    return [m for net in nets for m in net.modules() if isinstance(m, _BatchNorm)]


def _mixture(mean_a: torch.Tensor, var_a: torch.Tensor, mean_b: torch.Tensor, var_b: torch.Tensor,
             w: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and variance of ``(1 - w) A + w B`` (a mixture of the two distributions)."""
    return (1 - w) * mean_a + w * mean_b, (1 - w) * var_a + w * var_b + w * (1 - w) * (mean_b - mean_a) ** 2


def remember_source_stats(net: torch.nn.Module) -> None:
    """Keep each BatchNorm layer's current (source) statistics for a source prior (survives deepcopy)."""
    for layer in batchnorm_layers(net):
        layer.source_stats = (layer.running_mean.clone(), layer.running_var.clone())


@torch.no_grad()
def _fold_in(layer: _BatchNorm, inputs: tuple[torch.Tensor, ...], prior: float = 0.0) -> None:
    x = inputs[0].detach()
    per_channel = x.transpose(0, 1).reshape(x.shape[1], -1)  # a view for one frame (batch 1)
    m, old_mean, old_var = layer.momentum, layer.running_mean, layer.running_var
    mean = per_channel.mean(1)
    centred = per_channel - mean[:, None]
    var = (centred * centred).sum(1) / max(per_channel.shape[1] - 1, 1)  # ~10x faster than torch.var_mean on CPU
    if prior > 0:
        mean, var = _mixture(mean, var, *layer.source_stats, prior)
    # new tensors, not in-place updates: an earlier forward of the same step (pose net on two pairs) saved the
    # old ones for its backward pass
    layer.running_mean, layer.running_var = _mixture(old_mean, old_var, mean, var, m)


@contextmanager
def follow_stream(*nets: torch.nn.Module, enabled: bool = True, prior: float = 0.0) -> Iterator[None]:
    """While active, every forward pass of ``nets`` updates their BatchNorm running statistics first
    (``prior``: weight of the remembered source statistics in each folded frame)."""
    hook = partial(_fold_in, prior=prior)
    handles = [layer.register_forward_pre_hook(hook) for layer in batchnorm_layers(*nets)] if enabled else []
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

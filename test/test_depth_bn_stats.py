"""BatchNorm running statistics that follow the stream (mono3d_ros.depth.bn_stats)."""
import copy

import torch

from mono3d_ros.depth.bn_stats import (batchnorm_layers, copy_running_stats, follow_stream, remember_source_stats,
                                       set_momentum)


def _net() -> torch.nn.Module:
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Conv2d(3, 4, 3), torch.nn.BatchNorm2d(4), torch.nn.ReLU(),
                              torch.nn.Conv2d(4, 2, 1), torch.nn.BatchNorm2d(2))
    for layer in batchnorm_layers(net):
        layer.running_mean.uniform_(-1, 1)
        layer.running_var.uniform_(0.5, 2)
    return net.eval()


def test_a_followed_frame_updates_the_mean_as_train_mode_does():
    net, x = _net(), torch.randn(1, 3, 9, 7) * 3 + 1
    reference = copy.deepcopy(net).train()
    reference(x)                                  # PyTorch's own running-statistics update
    with follow_stream(net):
        net(x)
    first, first_ref = batchnorm_layers(net)[0], batchnorm_layers(reference)[0]
    torch.testing.assert_close(first.running_mean, first_ref.running_mean)
    assert not net.training                       # normalised with running statistics, not the frame's


def test_a_stream_of_single_frames_estimates_the_domain_variance():
    """Frames whose means differ: the folded variance is the total (within + between frames) variance."""
    layer = torch.nn.BatchNorm2d(1, momentum=0.005).eval()
    gen = torch.Generator().manual_seed(0)
    with follow_stream(layer):
        for _ in range(3000):  # frame means ~ N(3, 2^2), pixels around them ~ N(., 1): total variance 5
            layer(3 + 2 * torch.randn(1, generator=gen) + torch.randn(1, 1, 16, 16, generator=gen))
    assert abs(float(layer.running_mean) - 3) < 0.4
    assert abs(float(layer.running_var) - 5) < 0.8  # PyTorch's rule would give ~1 (within-frame only)


def test_statistics_change_only_inside_the_context_and_with_the_momentum():
    net, x = _net(), torch.randn(2, 3, 8, 8)
    before = [layer.running_mean.clone() for layer in batchnorm_layers(net)]
    net(x)
    with follow_stream(net, enabled=False):
        net(x)
    assert all(torch.equal(b, layer.running_mean) for b, layer in zip(before, batchnorm_layers(net)))
    set_momentum(net, 0.25)
    layer = batchnorm_layers(net)[0]
    with follow_stream(net):
        net(x)
    expected = 0.75 * before[0] + 0.25 * net[0](x).mean((0, 2, 3))
    torch.testing.assert_close(layer.running_mean, expected.detach())


def test_copy_running_stats_leaves_the_weights():
    source, target = _net(), _net()
    for layer in batchnorm_layers(source):
        layer.running_mean.add_(5)
    weights = [p.clone() for p in target.parameters()]
    copy_running_stats(source, target)
    assert all(torch.equal(a.running_mean, b.running_mean)
               for a, b in zip(batchnorm_layers(source), batchnorm_layers(target)))
    assert all(torch.equal(w, p) for w, p in zip(weights, target.parameters()))


def test_a_source_prior_keeps_that_share_of_the_source_statistics():
    """prior w: after many frames the statistics are the mixture w source + (1 - w) stream."""
    layer = torch.nn.BatchNorm2d(1, momentum=0.05).eval()
    remember_source_stats(layer)                   # source: mean 0, variance 1
    gen = torch.Generator().manual_seed(1)
    with follow_stream(layer, prior=0.25):
        for _ in range(400):                       # stream: mean 4, variance 1
            layer(4 + torch.randn(1, 1, 32, 32, generator=gen))
    # mixture of N(0, 1) (0.25) and N(4, 1) (0.75): mean 3, variance 1 + 0.25 * 0.75 * 16 = 4
    assert abs(float(layer.running_mean) - 3) < 0.05
    assert abs(float(layer.running_var) - 4) < 0.2

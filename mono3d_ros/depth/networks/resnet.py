"""ResNet encoders with torchvision parameter names (``conv1``, ``bn1``, ``layer1..4``, ``downsample.0/1``).

Written for this project (no torchvision here).  The names and shapes match torchvision's ResNet-18/50 and
Monodepth2's ``ResnetEncoder`` (``encoder.<torchvision name>``), so published ``encoder.pth`` /
``pose_encoder.pth`` files load directly.  ``base_width`` < 64 gives the narrower "lite" variants used for
real-time CPU inference; ``num_input_images`` > 1 stacks frames along channels (pose encoder: conv1 has 3N inputs).
"""
from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

#: Monodepth2's input normalisation (``(x - 0.45) / 0.225``); the default for imported checkpoints.
MONODEPTH2_NORMALISATION = ((0.45, 0.45, 0.45), (0.225, 0.225, 0.225))


def conv3x3(in_ch: int, out_ch: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)


def conv1x1(in_ch: int, out_ch: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_ch, out_ch, 1, stride, bias=False)


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, in_ch: int, width: int, stride: int = 1, downsample: nn.Module | None = None) -> None:
        super().__init__()
        self.conv1 = conv3x3(in_ch, width, stride)
        self.bn1 = nn.BatchNorm2d(width)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = conv3x3(width, width)
        self.bn2 = nn.BatchNorm2d(width)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(out)) + identity)


class Bottleneck(nn.Module):
    """torchvision's v1.5 bottleneck: the stride sits on the 3x3 convolution."""

    expansion = 4

    def __init__(self, in_ch: int, width: int, stride: int = 1, downsample: nn.Module | None = None) -> None:
        super().__init__()
        self.conv1 = conv1x1(in_ch, width)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = conv3x3(width, width, stride)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = conv1x1(width, width * self.expansion)
        self.bn3 = nn.BatchNorm2d(width * self.expansion)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        return self.relu(self.bn3(self.conv3(out)) + identity)


#: depth -> (block, blocks per stage)
RESNET_SPECS: dict[int, tuple[type[nn.Module], tuple[int, int, int, int]]] = {
    18: (BasicBlock, (2, 2, 2, 2)),
    34: (BasicBlock, (3, 4, 6, 3)),
    50: (Bottleneck, (3, 4, 6, 3)),
}


class ResNet(nn.Module):
    """The convolutional trunk of torchvision's ResNet (no ``fc``: the depth/pose nets never use it)."""

    def __init__(self, num_layers: int = 18, base_width: int = 64, num_input_images: int = 1) -> None:
        super().__init__()
        if num_layers not in RESNET_SPECS:
            raise ValueError(f"ResNet depth must be one of {sorted(RESNET_SPECS)}, got {num_layers}")
        block, blocks = RESNET_SPECS[num_layers]
        self.conv1 = nn.Conv2d(3 * num_input_images, base_width, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(base_width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        in_ch = base_width
        for i, n in enumerate(blocks):
            width = base_width * 2 ** i
            stride = 1 if i == 0 else 2
            downsample = None
            if stride != 1 or in_ch != width * block.expansion:
                downsample = nn.Sequential(conv1x1(in_ch, width * block.expansion, stride),
                                           nn.BatchNorm2d(width * block.expansion))
            layers = [block(in_ch, width, stride, downsample)]
            in_ch = width * block.expansion
            layers += [block(in_ch, width) for _ in range(n - 1)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*layers))
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)


class ResnetEncoder(nn.Module):
    """Multi-scale features of an RGB image (or ``num_input_images`` stacked images) in [0, 1].

    Returns 5 feature maps at strides 2, 4, 8, 16, 32 with ``num_ch_enc`` channels.  Normalisation
    (mean/std per channel) happens inside, as in Monodepth2; it is not part of the state dict.
    """

    def __init__(self, num_layers: int = 18, base_width: int = 64, num_input_images: int = 1,
                 normalisation: tuple[Sequence[float], Sequence[float]] = MONODEPTH2_NORMALISATION) -> None:
        super().__init__()
        self.encoder = ResNet(num_layers, base_width, num_input_images)
        expansion = RESNET_SPECS[num_layers][0].expansion
        self.num_ch_enc = [base_width] + [base_width * 2 ** i * expansion for i in range(4)]
        mean, std = (torch.tensor(v, dtype=torch.float32).repeat(num_input_images).view(1, -1, 1, 1)
                     for v in normalisation)
        self.register_buffer("mean", mean, persistent=False)
        self.register_buffer("std", std, persistent=False)

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        e = self.encoder
        x = e.relu(e.bn1(e.conv1((image - self.mean) / self.std)))
        features = [x]
        x = e.layer1(e.maxpool(x))
        features.append(x)
        for layer in (e.layer2, e.layer3, e.layer4):
            x = layer(x)
            features.append(x)
        return features

"""Photometric jitter of the depth training images (mono3d_ros/depth/augment.py)."""
import pytest
import torch

from mono3d_ros.depth.augment import AUGMENTATIONS, PhotometricJitter

NEUTRAL = PhotometricJitter(brightness=(1, 1), contrast=(1, 1), saturation=(1, 1), white_balance=(1, 1),
                            gamma=(1, 1), noise_std=0.0)


def _images(B=16, T=3, H=8, W=10, seed=0):
    return torch.rand(B, T, 3, H, W, generator=torch.Generator().manual_seed(seed))


def test_neutral_ranges_are_the_identity():
    x = _images()
    assert torch.allclose(NEUTRAL(x, torch.Generator().manual_seed(1)), x, atol=1e-6)


def test_photometric_stays_in_range_is_reproducible_and_changes_the_image():
    x = _images()
    a = AUGMENTATIONS["photometric"](x, torch.Generator().manual_seed(3))
    b = AUGMENTATIONS["photometric"](x, torch.Generator().manual_seed(3))
    assert a.shape == x.shape and float(a.min()) >= 0 and float(a.max()) <= 1
    assert torch.equal(a, b)
    per_sample_change = (a - x).abs().mean(dim=(1, 2, 3, 4))
    assert float(per_sample_change.min()) > 1e-3


def test_one_draw_per_sample_shared_by_its_frames():
    frame = _images(B=6, T=1)
    x = frame.expand(6, 3, 3, 8, 10).contiguous()  # three identical frames per sample
    y = PhotometricJitter(noise_std=0.0)(x, torch.Generator().manual_seed(5))
    assert torch.allclose(y[:, 0], y[:, 1]) and torch.allclose(y[:, 0], y[:, 2])
    assert not torch.allclose(y[0], y[1])  # but different samples get different draws
    noisy = PhotometricJitter(noise_std=0.05)(x, torch.Generator().manual_seed(5))
    assert not torch.allclose(noisy[:, 0], noisy[:, 1])  # sensor noise is per frame


def test_each_factor_does_what_it_says():
    gen = lambda: torch.Generator().manual_seed(0)  # noqa: E731
    x = torch.full((4, 1, 3, 4, 4), 0.25)
    x[:, :, 0] = 0.5
    darker = PhotometricJitter(brightness=(0.5, 0.5), contrast=(1, 1), saturation=(1, 1), white_balance=(1, 1),
                               gamma=(1, 1), noise_std=0.0)(x, gen())
    assert torch.allclose(darker, x * 0.5)
    grey = PhotometricJitter(brightness=(1, 1), contrast=(1, 1), saturation=(1e-6, 1e-6), white_balance=(1, 1),
                             gamma=(1, 1), noise_std=0.0)(x, gen())
    assert float((grey[:, :, 0] - grey[:, :, 1]).abs().max()) < 1e-5  # no colour left
    luma = 0.299 * 0.5 + 0.587 * 0.25 + 0.114 * 0.25
    assert torch.allclose(grey[:, :, 0], torch.full_like(grey[:, :, 0], luma), atol=1e-5)
    flat = PhotometricJitter(brightness=(1, 1), contrast=(1e-6, 1e-6), saturation=(1, 1), white_balance=(1, 1),
                             gamma=(1, 1), noise_std=0.0)(torch.rand(2, 1, 3, 4, 4), gen())
    assert float(flat.std(dim=(1, 3, 4)).max()) < 1e-5  # contrast 0: every pixel the mean grey
    gamma = PhotometricJitter(brightness=(1, 1), contrast=(1, 1), saturation=(1, 1), white_balance=(1, 1),
                              gamma=(2, 2), noise_std=0.0)(x, gen())
    assert torch.allclose(gamma, x ** 2)


def test_brightness_choice_keeps_the_old_gain_range():
    x = torch.full((400, 1, 3, 2, 2), 0.5)
    y = AUGMENTATIONS["brightness"](x, torch.Generator().manual_seed(0))
    gain = y[:, 0, 0, 0, 0] / 0.5
    assert float(gain.min()) >= 0.8 - 1e-6 and float(gain.max()) <= 1.2 + 1e-6
    assert torch.allclose(y, y[:, :, :1].expand_as(y))  # the same gain on every channel: no colour change


def test_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="B, T, 3, H, W"):
        AUGMENTATIONS["photometric"](torch.rand(2, 3, 4, 4), torch.Generator())

"""Image <-> numpy: every encoding, row padding, endianness, colour and depth helpers, error cases."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from msg_adapters.header import make_header, stamp_to_ns
from msg_adapters.image import (depth_to_image, image_to_depth, image_to_numpy, image_to_rgb8, infer_encoding,
                                metres_to_depth, numpy_to_image, pixel_format, to_rgb8)

ENCODINGS = ["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "16UC1", "32FC1", "8UC1", "8UC3", "32FC3",
             "rgb16", "bgra16", "8SC2", "16SC1", "32SC4", "64FC1", "bayer_grbg8", "bayer_rggb16", "yuv422"]
FLAVORS = ["rclpy", "rosbags"]
RNG = np.random.default_rng(0)


def random_pixels(encoding: str, height: int = 5, width: int = 7) -> np.ndarray:
    dtype, channels = pixel_format(encoding)
    shape = (height, width) if channels == 1 else (height, width, channels)
    raw = RNG.integers(0, 256, size=int(np.prod(shape)) * dtype.itemsize, dtype=np.uint8)
    pixels = raw.view(dtype).reshape(shape)
    return np.nan_to_num(pixels) if dtype.kind == "f" else pixels


def raw_image(pixels: np.ndarray, encoding: str, padding: int = 0, bigendian: bool = False) -> SimpleNamespace:
    """A duck-typed Image built by hand (the adapter must not care about the message class)."""
    height, width = pixels.shape[:2]
    rows = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<")).reshape(height, -1).view(np.uint8)
    garbage = np.full((height, padding), 0xAB, np.uint8)
    data = np.hstack([rows, garbage]).tobytes()
    return SimpleNamespace(height=height, width=width, encoding=encoding, is_bigendian=int(bigendian),
                           step=rows.shape[1] + padding, data=data)


@pytest.mark.parametrize("flavor", FLAVORS)
@pytest.mark.parametrize("encoding", ENCODINGS)
def test_round_trip_every_encoding(encoding: str, flavor: str) -> None:
    pixels = random_pixels(encoding)
    msg = numpy_to_image(pixels, encoding, make_header(1_500_000_007, "cam", flavor), flavor)
    assert (msg.encoding, msg.height, msg.width, msg.is_bigendian) == (encoding, 5, 7, 0)
    assert msg.step == 7 * pixels.itemsize * (1 if pixels.ndim == 2 else pixels.shape[2])
    assert stamp_to_ns(msg.header.stamp) == 1_500_000_007 and msg.header.frame_id == "cam"
    back = image_to_numpy(msg)
    assert back.dtype == pixels.dtype and back.shape == pixels.shape
    np.testing.assert_array_equal(back, pixels)


@pytest.mark.parametrize("bigendian", [False, True])
@pytest.mark.parametrize("encoding", ["rgb8", "mono16", "16UC1", "32FC1", "32FC3", "64FC1"])
def test_step_padding_and_endianness_are_honoured(encoding: str, bigendian: bool) -> None:
    pixels = random_pixels(encoding, 4, 3)
    out = image_to_numpy(raw_image(pixels, encoding, padding=5, bigendian=bigendian))
    assert out.dtype.isnative
    np.testing.assert_array_equal(out, pixels)


def test_output_is_little_endian_and_dense_for_big_endian_input_array() -> None:
    pixels = np.arange(12, dtype=">u2").reshape(3, 4)
    msg = numpy_to_image(pixels, "16UC1")
    assert msg.is_bigendian == 0 and msg.step == 8
    assert bytes(msg.data) == np.arange(12, dtype="<u2").tobytes()


def test_view_is_read_only_unless_copied() -> None:
    msg = numpy_to_image(random_pixels("rgb8"), "rgb8")
    assert not image_to_numpy(msg).flags.writeable
    copy = image_to_numpy(msg, copy=True)
    copy[0, 0, 0] ^= 1  # writable, and the message is unchanged
    assert image_to_numpy(msg)[0, 0, 0] != copy[0, 0, 0]


def test_empty_image() -> None:
    msg = numpy_to_image(np.zeros((0, 4, 3), np.uint8), "rgb8")
    assert image_to_numpy(msg).shape == (0, 4, 3)


@pytest.mark.parametrize("change, message", [
    ({"encoding": "yuv422_weird"}, "unsupported image encoding"),
    ({"step": 5}, "smaller than width"),
    ({"data": bytes(10)}, "expected height\\*step"),
    ({"height": -1}, "negative"),
])
def test_bad_messages_raise_value_error(change: dict, message: str) -> None:
    msg = raw_image(random_pixels("rgb8", 2, 3), "rgb8")
    for key, value in change.items():
        setattr(msg, key, value)
    with pytest.raises(ValueError, match=message):
        image_to_numpy(msg)


@pytest.mark.parametrize("pixels, encoding, message", [
    (np.zeros((2, 3), np.float32), "mono8", "needs uint8"),
    (np.zeros((2, 3, 4), np.uint8), "rgb8", "needs shape"),
    (np.zeros((2, 3), np.uint8), "bogus", "unsupported"),
    (np.zeros(3, np.uint8), None, "images are"),
    (np.zeros((2, 2), np.complex64), None, "no image encoding"),
])
def test_bad_arrays_raise_value_error(pixels: np.ndarray, encoding: str | None, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        numpy_to_image(pixels, encoding)


@pytest.mark.parametrize("pixels, expected", [
    (np.zeros((1, 1), np.uint8), "mono8"), (np.zeros((1, 1, 3), np.uint8), "rgb8"),
    (np.zeros((1, 1, 4), np.uint8), "rgba8"), (np.zeros((1, 1), np.uint16), "16UC1"),
    (np.zeros((1, 1), np.float32), "32FC1"), (np.zeros((1, 1, 2), np.int16), "16SC2"),
    (np.zeros((1, 1), ">f4"), "32FC1"),
])
def test_infer_encoding(pixels: np.ndarray, expected: str) -> None:
    assert infer_encoding(pixels) == expected


def test_colour_encodings_to_rgb8() -> None:
    rgb = random_pixels("rgb8")
    alpha = np.full(rgb.shape[:2] + (1,), 9, np.uint8)
    cases = {"rgb8": rgb, "bgr8": rgb[..., ::-1], "rgba8": np.dstack([rgb, alpha]),
             "bgra8": np.dstack([rgb[..., ::-1], alpha])}
    for encoding, pixels in cases.items():
        out = image_to_rgb8(numpy_to_image(np.ascontiguousarray(pixels), encoding))
        assert out.dtype == np.uint8 and out.flags.c_contiguous
        np.testing.assert_array_equal(out, rgb, err_msg=encoding)
    np.testing.assert_array_equal(to_rgb8(rgb[..., 0], "mono8"), np.repeat(rgb[..., :1], 3, axis=2))


def test_16_bit_colour_is_scaled_to_8_bits() -> None:
    mono = np.array([[0, 257, 65535, 32896]], np.uint16)
    np.testing.assert_array_equal(to_rgb8(mono, "mono16")[..., 1], [[0, 1, 255, 128]])
    bgr = np.array([[[65535, 0, 257]]], np.uint16)
    np.testing.assert_array_equal(to_rgb8(bgr, "bgr16"), [[[1, 0, 255]]])


@pytest.mark.parametrize("pattern, offsets", [("rggb", (0, 1, 1, 2)), ("bggr", (2, 1, 1, 0)),
                                             ("gbrg", (1, 2, 0, 1)), ("grbg", (1, 0, 2, 1))])
@pytest.mark.parametrize("bits", [8, 16])
def test_bayer_mosaic_of_a_flat_colour_demosaics_to_that_colour(pattern: str, offsets: tuple, bits: int) -> None:
    colour = np.array([200, 100, 50])
    dtype = np.uint8 if bits == 8 else np.uint16
    scale = 1 if bits == 8 else 257
    mosaic = np.zeros((8, 10), dtype)
    for (row, col), channel in zip([(0, 0), (0, 1), (1, 0), (1, 1)], offsets):
        mosaic[row::2, col::2] = colour[channel] * scale
    rgb = image_to_rgb8(numpy_to_image(mosaic, f"bayer_{pattern}{bits}"))
    assert rgb.shape == (8, 10, 3)
    np.testing.assert_array_equal(rgb[2:-2, 2:-2], np.broadcast_to(colour, (4, 6, 3)))


@pytest.mark.parametrize("encoding, luma_channel", [("yuv422", 1), ("yuv422_yuy2", 0)])
def test_yuv422_grey_converts_to_grey(encoding: str, luma_channel: int) -> None:
    pixels = np.full((2, 4, 2), 128, np.uint8)
    pixels[..., luma_channel] = 100
    rgb = image_to_rgb8(numpy_to_image(pixels, encoding))
    assert rgb.shape == (2, 4, 3) and np.ptp(rgb) == 0 and abs(int(rgb[0, 0, 0]) - 100) <= 3
    with pytest.raises(ValueError, match="even width"):
        to_rgb8(np.zeros((2, 3, 2), np.uint8), encoding)


def test_depth_encodings_are_rejected_as_colour() -> None:
    with pytest.raises(ValueError, match="not a colour image"):
        image_to_rgb8(numpy_to_image(np.zeros((2, 2), np.float32), "32FC1"))


def test_32fc1_depth_marks_nonpositive_and_nonfinite_invalid() -> None:
    depth = np.array([[1.5, 0.0, -2.0], [np.inf, -np.inf, np.nan]], np.float32)
    out = image_to_depth(numpy_to_image(depth, "32FC1"))
    assert out[0, 0] == np.float32(1.5) and np.isnan(out.ravel()[1:]).all()


def test_16uc1_depth_is_millimetres_with_zero_invalid() -> None:
    out = image_to_depth(numpy_to_image(np.array([[0, 1, 65535]], np.uint16), "16UC1"))
    assert np.isnan(out[0, 0])
    np.testing.assert_allclose(out[0, 1:], [0.001, 65.535], rtol=1e-6)


def test_metres_to_16uc1_rounds_and_invalidates_out_of_range() -> None:
    mm = metres_to_depth(np.array([[1.2344, np.nan, 70.0, -1.0, 0.0004]]), "16UC1")
    np.testing.assert_array_equal(mm, [[1234, 0, 0, 0, 0]])


@pytest.mark.parametrize("encoding", ["32FC1", "16UC1"])
def test_depth_image_round_trip(encoding: str) -> None:
    depth = np.array([[0.5, np.nan, 12.25], [3.0, np.inf, 0.0]], np.float32)
    out = image_to_depth(depth_to_image(depth, encoding=encoding, flavor="rosbags"))
    expected = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    np.testing.assert_allclose(out, expected, rtol=1e-6, equal_nan=True)


def test_depth_rejects_other_encodings() -> None:
    with pytest.raises(ValueError, match="depth images"):
        image_to_depth(numpy_to_image(np.zeros((2, 2), np.uint8), "mono8"))
    with pytest.raises(ValueError, match="depth images"):
        metres_to_depth(np.zeros((2, 2)), "mono8")

"""CompressedImage <-> numpy: jpeg/png format strings of image_transport, compressedDepth, bad data."""
from __future__ import annotations

import struct
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from msg_adapters.compressed import (CompressedFormat, compressed_depth_to_metres, compressed_to_numpy,
                                     compressed_to_rgb8, depth_to_compressed_depth, numpy_to_compressed,
                                     parse_format)
from msg_adapters.header import make_header, stamp_to_ns


def smooth_rgb(height: int = 24, width: int = 32) -> np.ndarray:
    v, u = np.mgrid[0:height, 0:width]
    return np.stack([u * 255 // width, v * 255 // height, np.full_like(u, 90)], axis=-1).astype(np.uint8)


@pytest.mark.parametrize("text, expected", [
    ("jpeg", CompressedFormat(None, "jpeg")),
    ("png", CompressedFormat(None, "png")),
    ("rgb8; jpeg compressed bgr8", CompressedFormat("rgb8", "jpeg")),
    ("mono16; png compressed mono16", CompressedFormat("mono16", "png")),
    ("bgr8; JPG compressed ", CompressedFormat("bgr8", "jpeg")),
    ("32FC1; compressedDepth png", CompressedFormat("32FC1", "png", depth=True)),
    ("16UC1; compressedDepth", CompressedFormat("16UC1", "png", depth=True)),
])
def test_parse_format(text: str, expected: CompressedFormat) -> None:
    assert parse_format(text) == expected


@pytest.mark.parametrize("text", ["", "tiff", "rgb8; webp compressed bgr8", "16UC1; compressedDepth rvl"])
def test_unsupported_formats(text: str) -> None:
    with pytest.raises(ValueError, match="unsupported"):
        parse_format(text)


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "rgba8", "bgra8", "mono8"])
def test_png_round_trip_is_exact_and_format_matches_the_plugin(encoding: str, flavor: str) -> None:
    rgb = smooth_rgb()
    pixels = {"rgb8": rgb, "bgr8": rgb[..., ::-1], "mono8": rgb[..., 0],
              "rgba8": np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)]),
              "bgra8": np.dstack([rgb[..., ::-1], np.full(rgb.shape[:2], 255, np.uint8)])}[encoding]
    pixels = np.ascontiguousarray(pixels)
    msg = numpy_to_compressed(pixels, encoding, make_header(9, "cam", flavor), "png", flavor=flavor)
    target = "mono8" if encoding == "mono8" else "bgr8"
    assert msg.format == f"{encoding}; png compressed {target}" and stamp_to_ns(msg.header.stamp) == 9
    decoded, decoded_encoding = compressed_to_numpy(msg)
    assert decoded_encoding == encoding
    np.testing.assert_array_equal(decoded, pixels)
    expected_rgb = np.repeat(rgb[..., :1], 3, axis=2) if encoding == "mono8" else rgb
    np.testing.assert_array_equal(compressed_to_rgb8(msg), expected_rgb)


def test_jpeg_round_trip_is_close() -> None:
    rgb = smooth_rgb()
    msg = numpy_to_compressed(rgb, "rgb8", codec="jpeg", quality=95)
    assert msg.format == "rgb8; jpeg compressed bgr8"
    assert np.abs(compressed_to_rgb8(msg).astype(int) - rgb).mean() < 3.0


def test_16_bit_png_keeps_16_bits_and_jpeg_scales_to_8() -> None:
    mono = (np.arange(24 * 32).reshape(24, 32) * 80).astype(np.uint16)
    msg = numpy_to_compressed(mono, "mono16", codec="png")
    assert msg.format == "mono16; png compressed mono16"
    np.testing.assert_array_equal(compressed_to_numpy(msg)[0], mono)
    jpeg = numpy_to_compressed(mono, "mono16", codec="jpeg")
    assert jpeg.format == "mono16; jpeg compressed mono8"
    decoded, encoding = compressed_to_numpy(jpeg)
    assert encoding == "mono16" and decoded.dtype == np.uint16
    assert np.abs(decoded.astype(int) - mono).mean() < 3 * 257


def test_plain_format_from_other_tools_is_bgr() -> None:
    bgr = smooth_rgb()[..., ::-1]
    data = cv2.imencode(".png", np.ascontiguousarray(bgr))[1].tobytes()
    msg = SimpleNamespace(format="png", data=data)
    decoded, encoding = compressed_to_numpy(msg)
    assert encoding == "bgr8"
    np.testing.assert_array_equal(compressed_to_rgb8(msg), smooth_rgb())


def test_compressed_depth_known_answer_built_like_the_plugin() -> None:
    """Inverse depth A / z + B with the plugin's defaults (quantization 100, depth_max 10)."""
    quant_a, quant_b = 100.0 * 101.0, 1.0 - 100.0 * 101.0 / 10.0
    stored = np.array([[int(quant_a / 2.0 + quant_b), 0], [int(quant_a / 5.0 + quant_b), 1]], np.uint16)
    data = struct.pack("<iff", 0, quant_a, quant_b) + cv2.imencode(".png", stored)[1].tobytes()
    depth = compressed_depth_to_metres(SimpleNamespace(format="32FC1; compressedDepth png", data=data))
    assert depth[0, 0] == pytest.approx(2.0) and depth[1, 0] == pytest.approx(5.0, rel=1e-4)
    assert np.isnan(depth[0, 1])
    assert depth[1, 1] == pytest.approx(quant_a / (1 - quant_b))


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
def test_compressed_depth_round_trips(flavor: str) -> None:
    depth = np.linspace(0.3, 9.9, 64, dtype=np.float32).reshape(8, 8)
    depth[0, 0], depth[0, 1], depth[0, 2] = np.nan, 12.0, 0.0
    msg = depth_to_compressed_depth(depth, flavor=flavor)
    assert msg.format == "32FC1; compressedDepth png"
    out = compressed_depth_to_metres(msg)
    assert np.isnan(out[0, :3]).all()
    valid = np.isfinite(depth) & (depth > 0) & (depth < 10)
    step = depth[valid] ** 2 / (100.0 * 101.0)  # one inverse-depth quantum in metres
    assert (np.abs(out[valid] - depth[valid]) <= 1.05 * step + 1e-6).all()
    millimetres = depth_to_compressed_depth(depth, encoding="16UC1", flavor=flavor)
    assert millimetres.format == "16UC1; compressedDepth png"
    np.testing.assert_allclose(compressed_depth_to_metres(millimetres)[valid], np.rint(depth[valid] * 1000) / 1000,
                               rtol=1e-6)


@pytest.mark.parametrize("msg, message", [
    (SimpleNamespace(format="jpeg", data=b"not a jpeg"), "could not decode"),
    (SimpleNamespace(format="png", data=b""), "could not decode"),
    (SimpleNamespace(format="32FC1; compressedDepth png", data=b"\0" * 12), "no image after its header"),
    (SimpleNamespace(format="rgb8; jpeg compressed bgr8", data=b"x"), "could not decode"),
    (SimpleNamespace(format="32FC1; compressedDepth png", data=b"\0" * 40), "could not decode"),
    (SimpleNamespace(format="png", data=b"\0" * 12), "could not decode"),
    (SimpleNamespace(format="32FC1; compressedDepth png", data=b"\0"), "no image"),
])
def test_bad_data_raises_value_error(msg: SimpleNamespace, message: str) -> None:
    decode = compressed_depth_to_metres if "Depth" in msg.format else compressed_to_numpy
    with pytest.raises(ValueError, match=message):
        decode(msg)


def test_wrong_decoder_for_the_transport() -> None:
    depth_msg = depth_to_compressed_depth(np.ones((2, 2)))
    with pytest.raises(ValueError, match="use compressed_depth_to_metres"):
        compressed_to_numpy(depth_msg)
    with pytest.raises(ValueError, match="not a 16UC1/32FC1 compressedDepth"):
        compressed_depth_to_metres(numpy_to_compressed(smooth_rgb(), "rgb8"))


@pytest.mark.parametrize("pixels, encoding, codec, message", [
    (np.zeros((2, 2), np.float32), "32FC1", "png", "colour or mono"),
    (np.zeros((0, 2, 3), np.uint8), "rgb8", "png", "empty"),
    (np.zeros((2, 2, 3), np.uint8), "rgb8", "webp", "codec must be"),
    (np.zeros((2, 2), np.uint8), "rgb8", "png", "needs shape"),
])
def test_bad_arrays_raise_value_error(pixels: np.ndarray, encoding: str, codec: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        numpy_to_compressed(pixels, encoding, codec=codec)


def test_decoding_restores_opencv_log_level_even_from_many_threads() -> None:
    from concurrent.futures import ThreadPoolExecutor

    logging = cv2.utils.logging
    before = logging.getLogLevel()
    good = numpy_to_compressed(smooth_rgb(), "rgb8", codec="png")
    bad = SimpleNamespace(format="png", data=b"\x89PNG\r\n\x1a\n" + b"x" * 30)

    def decode(i: int) -> bool:
        try:
            compressed_to_numpy(good if i % 2 else bad)
            return True
        except ValueError:
            return False

    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(decode, range(40)))
    assert results == [bool(i % 2) for i in range(40)]
    assert logging.getLogLevel() == before

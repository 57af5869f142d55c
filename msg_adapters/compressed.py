"""sensor_msgs/CompressedImage <-> numpy, as image_transport's ``compressed`` and ``compressedDepth`` write them.

``compressed`` format strings: ``"<encoding>; <jpeg|png> compressed <bgr8|bgr16|mono8|mono16>"`` (ROS 2) or
just ``"jpeg"`` / ``"png"`` (ROS 1 and other tools; then colour data is BGR). ``compressedDepth``:
``"<16UC1|32FC1>; compressedDepth[ png]"`` with a 12-byte header (int32 format, float32 quantisation
parameters A and B) before a 16-bit PNG; 32FC1 depth is stored as inverse depth ``A / z + B`` (0 = invalid).
"""
from __future__ import annotations

import io
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from msg_adapters.buffers import byte_view
from msg_adapters.factory import make
from msg_adapters.header import convert_header
from msg_adapters.image import check_pixels, depth_to_metres, metres_to_depth, pixel_format, to_rgb8

CODECS: tuple[str, ...] = ("jpeg", "png")
_CODEC_NAMES: dict[str, str] = {"jpeg": "jpeg", "jpg": "jpeg", "png": "png"}
_COLOUR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "rgb16", "bgr16", "rgba16", "bgra16")
_MONO_ENCODINGS = ("mono8", "mono16")
_DEPTH_HEADER = np.dtype([("format", "<i4"), ("quant_a", "<f4"), ("quant_b", "<f4")])
_INV_DEPTH = 0


@dataclass(frozen=True)
class CompressedFormat:
    """A parsed ``format`` string: original encoding (None if not given), codec, depth transport or not."""

    encoding: str | None
    codec: str
    depth: bool = False


def parse_format(text: str) -> CompressedFormat:
    """Parse a CompressedImage ``format``; ``ValueError`` if it names no jpeg/png codec."""
    head, _, tail = (part.strip() for part in str(text).partition(";"))
    if not tail:
        codec = _CODEC_NAMES.get(head.lower())
        if codec is None:
            raise ValueError(f"unsupported CompressedImage format {text!r}")
        return CompressedFormat(None, codec)
    words = tail.split()
    if words and words[0] == "compressedDepth":
        if words[1:] not in ([], ["png"]):
            raise ValueError(f"unsupported compressedDepth format {text!r} (only png)")
        return CompressedFormat(head, "png", depth=True)
    codec = _CODEC_NAMES.get(words[0].lower()) if words else None
    if codec is None:
        raise ValueError(f"unsupported CompressedImage format {text!r}")
    return CompressedFormat(head, codec)


def compressed_to_numpy(msg: Any) -> tuple[np.ndarray, str]:
    """Decoded pixels of a ``compressed`` CompressedImage and their encoding (the original one if named)."""
    form = parse_format(msg.format)
    if form.depth:
        raise ValueError("this is a compressedDepth image; use compressed_depth_to_metres")
    decoded = _decode(byte_view(msg.data))
    if form.encoding is None:
        return decoded, _decoded_encoding(decoded)
    return _convert_decoded(decoded, form.encoding), form.encoding


def compressed_size(msg: Any) -> tuple[int, int]:
    """(width, height) of a ``compressed`` CompressedImage from its codec header alone, without decoding.

    Lets a receiver refuse a huge image (a small PNG can hold gigapixels) before allocating its pixels."""
    try:
        with Image.open(io.BytesIO(bytes(byte_view(msg.data)))) as image:
            return image.size
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise ValueError(f"compressed image header cannot be read: {exc}") from None


def compressed_to_rgb8(msg: Any) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a ``compressed`` CompressedImage."""
    pixels, encoding = compressed_to_numpy(msg)
    return to_rgb8(pixels, encoding)


def numpy_to_compressed(pixels: np.ndarray, encoding: str, header: Any | None = None, codec: str = "jpeg",
                        quality: int = 95, flavor: str = "rclpy") -> Any:
    """CompressedImage of colour/mono ``pixels`` as the ROS 2 ``compressed`` plugin writes it.

    JPEG is 8-bit only (16-bit input is scaled down); PNG keeps 16 bits. Alpha is dropped by JPEG.
    """
    if codec not in CODECS:
        raise ValueError(f"codec must be one of {CODECS}, got {codec!r}")
    pixels = np.asarray(pixels)
    dtype, channels = check_pixels(pixels, encoding)
    if encoding not in _COLOUR_ENCODINGS + _MONO_ENCODINGS:
        raise ValueError(f"compressed images carry colour or mono encodings, not {encoding!r}")
    if pixels.size == 0:
        raise ValueError("cannot compress an empty image")
    bits = 16 if dtype.itemsize == 2 and codec == "png" else 8
    target = (f"bgr{bits}" if channels > 1 else f"mono{bits}")
    bgr = _convert_decoded(_bgr_order(pixels, encoding), target)
    if codec == "jpeg":
        ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    else:
        ok, data = cv2.imencode(".png", bgr)
    if not ok:
        raise ValueError(f"OpenCV could not encode a {bgr.shape} {bgr.dtype} image as {codec}")
    return make("sensor_msgs/msg/CompressedImage", flavor, header=convert_header(header, flavor),
                format=f"{encoding}; {codec} compressed {target}", data=data.tobytes())


def compressed_depth_to_metres(msg: Any) -> np.ndarray:
    """(H, W) float32 metres (NaN = invalid) of a ``compressedDepth`` CompressedImage (16UC1 or 32FC1)."""
    form = parse_format(msg.format)
    if not form.depth or form.encoding not in ("16UC1", "32FC1"):
        raise ValueError(f"not a 16UC1/32FC1 compressedDepth image: format {msg.format!r}")
    data = byte_view(msg.data)
    if data.size <= _DEPTH_HEADER.itemsize:
        raise ValueError(f"compressedDepth data of {data.size} bytes has no image after its header")
    header = data[:_DEPTH_HEADER.itemsize].view(_DEPTH_HEADER)[0]
    stored = _decode(data[_DEPTH_HEADER.itemsize:])
    if stored.dtype != np.uint16 or stored.ndim != 2:
        raise ValueError(f"compressedDepth image must be 16-bit single-channel, got {stored.dtype} {stored.shape}")
    if form.encoding == "16UC1":
        return depth_to_metres(stored, "16UC1")
    if int(header["format"]) != _INV_DEPTH:
        raise ValueError(f"unsupported compressedDepth coding {int(header['format'])} (only inverse depth)")
    quant_a, quant_b = np.float32(header["quant_a"]), np.float32(header["quant_b"])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        depth = quant_a / (stored.astype(np.float32) - quant_b)
    depth[stored == 0] = np.nan
    return depth_to_metres(depth, "32FC1")


def depth_to_compressed_depth(depth: np.ndarray, header: Any | None = None, encoding: str = "32FC1",
                              depth_max: float = 10.0, depth_quantization: float = 100.0,
                              flavor: str = "rclpy") -> Any:
    """compressedDepth CompressedImage of a depth map in metres (the plugin's defaults for 32FC1 coding)."""
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"depth must be a non-empty (H, W) array, got shape {depth.shape}")
    params = np.zeros(1, _DEPTH_HEADER)
    if encoding == "16UC1":
        stored = metres_to_depth(depth, "16UC1")
    elif encoding == "32FC1":
        if not (depth_max > 0 and depth_quantization > 0):
            raise ValueError("depth_max and depth_quantization must be positive")
        quant_a = np.float32(depth_quantization * (depth_quantization + 1.0))
        quant_b = np.float32(1.0 - quant_a / np.float32(depth_max))
        valid = np.isfinite(depth) & (depth > 0) & (depth < depth_max)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inverse = np.where(valid, quant_a / depth + quant_b, 0.0)
        stored = np.where(valid, np.clip(np.floor(inverse), 1, 65535), 0).astype(np.uint16)
        params[0] = (_INV_DEPTH, quant_a, quant_b)
    else:
        raise ValueError(f"compressedDepth encodings are 16UC1 and 32FC1, got {encoding!r}")
    ok, png = cv2.imencode(".png", stored)
    if not ok:
        raise ValueError("OpenCV could not encode the depth image as png")
    return make("sensor_msgs/msg/CompressedImage", flavor, header=convert_header(header, flavor),
                format=f"{encoding}; compressedDepth png", data=params.tobytes() + png.tobytes())


def _decode(data: np.ndarray) -> np.ndarray:
    """OpenCV's decoding of ``data``, with its own log lines about corrupt data silenced (we raise one)."""
    with _opencv_silenced():
        try:
            decoded = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
        except cv2.error:
            decoded = None
    if decoded is None:
        raise ValueError(f"could not decode {data.size} bytes of compressed image data")
    return decoded


_silence_lock = threading.Lock()
_silence_users = 0
_saved_log_level = 0


@contextmanager
def _opencv_silenced() -> Iterator[None]:
    """OpenCV's global log level at silent while any thread is inside (decoding stays parallel)."""
    global _silence_users, _saved_log_level
    logging = cv2.utils.logging
    with _silence_lock:
        if _silence_users == 0:
            _saved_log_level = logging.getLogLevel()
            logging.setLogLevel(logging.LOG_LEVEL_SILENT)
        _silence_users += 1
    try:
        yield
    finally:
        with _silence_lock:
            _silence_users -= 1
            if _silence_users == 0:
                logging.setLogLevel(_saved_log_level)


def _decoded_encoding(decoded: np.ndarray) -> str:
    channels = 1 if decoded.ndim == 2 else decoded.shape[2]
    bits = 8 * decoded.dtype.itemsize
    name = {1: "mono", 3: "bgr", 4: "bgra"}.get(channels)
    if name is None or bits not in (8, 16):
        raise ValueError(f"decoded image of {channels} channels of {decoded.dtype} has no ROS encoding")
    return f"{name}{bits}"


def _bgr_order(pixels: np.ndarray, encoding: str) -> np.ndarray:
    """Channels of ``pixels`` reordered to OpenCV's BGR(A) (mono unchanged)."""
    return pixels[..., [2, 1, 0, 3][:pixels.shape[2]]] if encoding.startswith("rgb") else pixels


def _convert_decoded(decoded: np.ndarray, encoding: str) -> np.ndarray:
    """OpenCV-ordered pixels (mono, BGR or BGRA; 8 or 16 bit) in ``encoding`` (colour or mono)."""
    if encoding not in _COLOUR_ENCODINGS + _MONO_ENCODINGS:
        raise ValueError(f"compressed images carry colour or mono encodings, not {encoding!r}")
    dtype, channels = pixel_format(encoding)
    if decoded.dtype not in (np.uint8, np.uint16) or decoded.ndim == 3 and decoded.shape[2] not in (3, 4):
        raise ValueError(f"decoded image of {decoded.dtype} {decoded.shape} has no ROS encoding")
    if decoded.dtype != dtype:
        scale = 257 if dtype == np.uint16 else 1 / 257
        decoded = np.rint(decoded.astype(np.float64) * scale).astype(dtype)
    if channels == 1:
        return decoded if decoded.ndim == 2 else cv2.cvtColor(decoded[..., :3], cv2.COLOR_BGR2GRAY)
    bgr = np.repeat(decoded[..., None], 3, axis=2) if decoded.ndim == 2 else decoded[..., :3]
    colour = bgr[..., ::-1] if encoding.startswith("rgb") else bgr
    if channels == 4:
        alpha = decoded[..., 3:] if decoded.ndim == 3 and decoded.shape[2] == 4 else \
            np.full(bgr.shape[:2] + (1,), np.iinfo(dtype).max, dtype)
        colour = np.concatenate([colour, alpha], axis=2)
    return np.ascontiguousarray(colour)

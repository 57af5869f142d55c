"""sensor_msgs/Image <-> numpy, colour conversion to RGB and depth images in metres (REP-118).

Encodings: the named ROS ones (rgb8 ... mono16, Bayer 8/16-bit, yuv422 / yuv422_yuy2) and every OpenCV
type ``{8U,8S,16U,16S,32S,32F,64F}C{1..4}``; ``to_rgb8`` demosaics Bayer and converts YUV with OpenCV.

Reading honours ``step`` (row padding) and ``is_bigendian`` and returns a read-only view of the message
buffer where it can (pass ``copy=True`` for a private, writable array). Writing produces little-endian,
densely packed rows. Single-channel images are (H, W) arrays, others (H, W, C).
"""
from __future__ import annotations

import re
from typing import Any

import numpy as np

from msg_adapters.buffers import byte_view
from msg_adapters.factory import make
from msg_adapters.header import convert_header

_NAMED: dict[str, tuple[str, int]] = {
    "rgb8": ("u1", 3), "bgr8": ("u1", 3), "rgba8": ("u1", 4), "bgra8": ("u1", 4), "mono8": ("u1", 1),
    "rgb16": ("u2", 3), "bgr16": ("u2", 3), "rgba16": ("u2", 4), "bgra16": ("u2", 4), "mono16": ("u2", 1),
    "yuv422": ("u1", 2), "yuv422_yuy2": ("u1", 2),
    **{f"bayer_{pattern}{bits}": (code, 1) for pattern in ("rggb", "bggr", "gbrg", "grbg")
       for bits, code in (("8", "u1"), ("16", "u2"))},
}
_CV_DEPTHS: dict[str, str] = {"8U": "u1", "8S": "i1", "16U": "u2", "16S": "i2", "32S": "i4", "32F": "f4", "64F": "f8"}
_CV_PATTERN = re.compile(r"(8U|8S|16U|16S|32S|32F|64F)C([1-4])")
_RGB_CHANNELS: dict[str, tuple[int, int, int]] = {
    "rgb8": (0, 1, 2), "rgba8": (0, 1, 2), "rgb16": (0, 1, 2), "rgba16": (0, 1, 2),
    "bgr8": (2, 1, 0), "bgra8": (2, 1, 0), "bgr16": (2, 1, 0), "bgra16": (2, 1, 0),
    "mono8": (0, 0, 0), "mono16": (0, 0, 0),
}
# encodings OpenCV converts to RGB; its Bayer names count from the second row (ROS RGGB = OpenCV BG)
_OPENCV_TO_RGB: dict[str, str] = {
    **{f"bayer_{pattern}{bits}": f"COLOR_Bayer{opencv}2RGB" for pattern, opencv in
       (("rggb", "BG"), ("bggr", "RG"), ("gbrg", "GR"), ("grbg", "GB")) for bits in ("8", "16")},
    "yuv422": "COLOR_YUV2RGB_UYVY", "yuv422_yuy2": "COLOR_YUV2RGB_YUY2",
}
DEPTH_ENCODINGS: tuple[str, ...] = ("32FC1", "16UC1")
_MM_PER_M = 1000.0


def pixel_format(encoding: str) -> tuple[np.dtype, int]:
    """Native-endian element dtype and channel count of an image encoding; ``ValueError`` if unknown."""
    if encoding in _NAMED:
        code, channels = _NAMED[encoding]
        return np.dtype(code), channels
    match = _CV_PATTERN.fullmatch(encoding)
    if match is None:
        raise ValueError(f"unsupported image encoding {encoding!r}")
    return np.dtype(_CV_DEPTHS[match[1]]), int(match[2])


def image_to_numpy(msg: Any, copy: bool = False) -> np.ndarray:
    """Pixels of a sensor_msgs/Image (rclpy or rosbags object) as an (H, W) or (H, W, C) array."""
    dtype, channels = pixel_format(msg.encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height < 0 or width < 0:
        raise ValueError(f"image size {width}x{height} is negative")
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise ValueError(f"image step {step} is smaller than width*bytes_per_pixel = {row_bytes}")
    data = byte_view(msg.data)
    if data.size != height * step:
        raise ValueError(f"image data has {data.size} bytes, expected height*step = {height * step}")
    if msg.is_bigendian and dtype.itemsize > 1:
        dtype = dtype.newbyteorder(">")
    rows = data.reshape(height, step)[:, :row_bytes] if height else np.empty((0, row_bytes), np.uint8)
    pixels = rows.view(dtype).reshape((height, width) if channels == 1 else (height, width, channels))
    if not pixels.dtype.isnative:
        return pixels.astype(pixels.dtype.newbyteorder("="))
    if copy:
        return pixels.copy()
    pixels.flags.writeable = False
    return pixels


def check_pixels(array: np.ndarray, encoding: str) -> tuple[np.dtype, int]:
    """``pixel_format(encoding)`` after checking that ``array`` has that dtype and shape (else ``ValueError``)."""
    dtype, channels = pixel_format(encoding)
    if array.dtype.newbyteorder("=") != dtype:
        raise ValueError(f"encoding {encoding} needs {dtype} pixels, got {array.dtype}")
    if not (array.ndim == 2 and channels == 1 or array.ndim == 3 and array.shape[2] == channels):
        raise ValueError(f"encoding {encoding} needs shape (H, W{'' if channels == 1 else f', {channels}'}),"
                         f" got {array.shape}")
    return dtype, channels


def infer_encoding(array: np.ndarray) -> str:
    """The usual encoding of an array: mono8/rgb8/rgba8 for uint8, 16UC1, 32FC1, else the OpenCV name."""
    if array.ndim not in (2, 3):
        raise ValueError(f"images are (H, W) or (H, W, C) arrays, got shape {array.shape}")
    channels = 1 if array.ndim == 2 else array.shape[2]
    dtype = array.dtype.newbyteorder("=")
    if dtype == np.uint8 and channels in (1, 3, 4):
        return {1: "mono8", 3: "rgb8", 4: "rgba8"}[channels]
    for depth, code in _CV_DEPTHS.items():
        if dtype == np.dtype(code):
            return f"{depth}C{channels}"
    raise ValueError(f"no image encoding for {array.dtype} arrays")


def numpy_to_image(array: np.ndarray, encoding: str | None = None, header: Any | None = None,
                   flavor: str = "rclpy") -> Any:
    """A dense, little-endian sensor_msgs/Image of ``flavor`` holding ``array`` (shape (H, W) or (H, W, C))."""
    array = np.asarray(array)
    encoding = infer_encoding(array) if encoding is None else encoding
    dtype, channels = check_pixels(array, encoding)
    height, width = array.shape[:2]
    data = np.ascontiguousarray(array, dtype=dtype.newbyteorder("<")).tobytes()
    return make("sensor_msgs/msg/Image", flavor, header=convert_header(header, flavor), height=height,
                width=width, encoding=encoding, is_bigendian=0, step=width * channels * dtype.itemsize, data=data)


def to_rgb8(pixels: np.ndarray, encoding: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB of pixels in a colour, mono, Bayer or YUV 4:2:2 encoding (16 bits scaled to 8)."""
    if encoding not in _RGB_CHANNELS and encoding not in _OPENCV_TO_RGB:
        raise ValueError(f"encoding {encoding!r} is not a colour image; expected one of "
                         f"{sorted(_RGB_CHANNELS) + sorted(_OPENCV_TO_RGB)}")
    dtype, channels = check_pixels(pixels, encoding)
    if encoding in _OPENCV_TO_RGB:
        rgb = _opencv_to_rgb(pixels, encoding)
    else:
        rgb = pixels.reshape(pixels.shape[0], pixels.shape[1], channels)[..., list(_RGB_CHANNELS[encoding])]
    if dtype.itemsize == 2:
        rgb = ((rgb.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    return np.ascontiguousarray(rgb, dtype=np.uint8)


def _opencv_to_rgb(pixels: np.ndarray, encoding: str) -> np.ndarray:
    import cv2  # only these encodings need OpenCV

    if pixels.size == 0:
        return np.zeros(pixels.shape[:2] + (3,), pixels.dtype)
    try:
        return cv2.cvtColor(np.ascontiguousarray(pixels), getattr(cv2, _OPENCV_TO_RGB[encoding]))
    except cv2.error:
        raise ValueError(f"OpenCV cannot convert a {pixels.shape[1]}x{pixels.shape[0]} {encoding} image "
                         "(YUV 4:2:2 needs an even width)") from None


def image_to_rgb8(msg: Any) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a colour or mono sensor_msgs/Image, whatever its encoding."""
    return to_rgb8(image_to_numpy(msg), msg.encoding)


def depth_to_metres(pixels: np.ndarray, encoding: str) -> np.ndarray:
    """float32 metres with NaN = invalid: 32FC1 metres (non-finite or <= 0 invalid), 16UC1 mm (0 invalid)."""
    if encoding == "32FC1":
        depth = np.array(pixels, dtype=np.float32)
        depth[~(depth > 0) | ~np.isfinite(depth)] = np.nan
        return depth
    if encoding == "16UC1":
        depth = pixels.astype(np.float32) / np.float32(_MM_PER_M)
        depth[pixels == 0] = np.nan
        return depth
    raise ValueError(f"depth images must be one of {DEPTH_ENCODINGS}, got {encoding!r}")


def image_to_depth(msg: Any) -> np.ndarray:
    """(H, W) float32 depth in metres, NaN = invalid, of a 32FC1 or 16UC1 sensor_msgs/Image."""
    return depth_to_metres(image_to_numpy(msg), msg.encoding)


def metres_to_depth(depth: np.ndarray, encoding: str = "32FC1") -> np.ndarray:
    """Pixels for a depth image: 32FC1 (invalid -> NaN) or 16UC1 millimetres (invalid or > 65.535 m -> 0)."""
    depth = np.asarray(depth, dtype=np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    if encoding == "32FC1":
        return np.where(valid, depth, np.float32(np.nan)).astype(np.float32)
    if encoding == "16UC1":
        with np.errstate(invalid="ignore"):
            mm = np.rint(depth.astype(np.float64) * _MM_PER_M)
        valid &= mm <= np.iinfo(np.uint16).max
        return np.where(valid, mm, 0).astype(np.uint16)
    raise ValueError(f"depth images must be one of {DEPTH_ENCODINGS}, got {encoding!r}")


def depth_to_image(depth: np.ndarray, header: Any | None = None, encoding: str = "32FC1",
                   flavor: str = "rclpy") -> Any:
    """sensor_msgs/Image of a float depth map in metres (REP-118 conventions of ``encoding``)."""
    return numpy_to_image(metres_to_depth(depth, encoding), encoding, header, flavor)

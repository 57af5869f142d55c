"""Decode and check a paired set of input messages into a :class:`~mono3d_ros.nodes.contract.Frame`.

Every reason to skip a frame raises :class:`BadInput` with a short cause (counted on /diagnostics) and
one clear line (logged).  Conversions are the adapters'; this module only decides what is acceptable.
"""
from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.nodes.contract import BadInput, Frame
from mono3d_ros.nodes.sync import CAMERA_INFO, IMAGE, Paired
from msg_adapters.camera_info import camera_info_to_camera
from msg_adapters.compressed import compressed_size, compressed_to_rgb8
from msg_adapters.header import stamp_to_ns
from msg_adapters.image import image_to_numpy, pixel_format, to_rgb8
from msg_adapters.keypoints import pointcloud2_to_keypoints


def decode(paired: Paired, extra_kinds: Mapping[str, str], params: Mapping[str, Any]) -> Frame:
    """The checked frame of ``paired``; ``extra_kinds`` maps each extra input name to its kind,
    ``params`` are the node's parameters (some decoders need one, e.g. ``keypoint_layout``)."""
    msg = paired.parts[IMAGE]
    image = decode_image(msg, params["max_image_pixels"])
    camera = decode_camera(paired.parts[CAMERA_INFO], image.shape[1], image.shape[0])
    extras = {}
    for name, kind in extra_kinds.items():
        if name in paired.parts:
            extras[name] = DECODERS[kind](name, paired.parts[name], camera, params)
    return Frame(image=image, camera=camera, stamp_ns=stamp_to_ns(msg.header.stamp),
                 frame_id=str(msg.header.frame_id), extras=extras)


def decode_image(msg: Any, max_pixels: int) -> np.ndarray:
    """H x W x 3 uint8 RGB of a sensor_msgs/Image or CompressedImage of at most ``max_pixels`` pixels."""
    return _raw_rgb(msg, max_pixels) if hasattr(msg, "encoding") else _compressed_rgb(msg, max_pixels)


def _check_size(width: int, height: int, max_pixels: int) -> None:
    """Refuse a huge image before its pixels are touched or decoded."""
    if width * height > max_pixels:
        raise BadInput("image_too_large", f"image {width}x{height} exceeds max_image_pixels={max_pixels}")


def _raw_rgb(msg: Any, max_pixels: int) -> np.ndarray:
    if int(msg.width) == 0 or int(msg.height) == 0:
        raise BadInput("empty_image", f"image is empty ({msg.width}x{msg.height})")
    _check_size(int(msg.width), int(msg.height), max_pixels)
    try:
        dtype, _ = pixel_format(msg.encoding)
    except ValueError:
        raise BadInput("encoding", f"unknown image encoding {msg.encoding!r}") from None
    try:
        pixels = image_to_numpy(msg)
    except ValueError as exc:
        raise BadInput("bad_image", f"image buffer inconsistent: {exc}") from None
    if dtype.kind == "f" and not np.isfinite(pixels).all():
        raise BadInput("non_finite_pixels", f"{msg.encoding} image holds NaN or infinite pixels")
    try:
        return to_rgb8(pixels, msg.encoding)
    except ValueError:
        raise BadInput("encoding", f"image encoding {msg.encoding!r} is not a colour or mono image") from None


def _compressed_rgb(msg: Any, max_pixels: int) -> np.ndarray:
    if len(msg.data) == 0:
        raise BadInput("empty_image", "compressed image has no data")
    try:
        _check_size(*compressed_size(msg), max_pixels)
        return compressed_to_rgb8(msg)
    except ValueError as exc:
        raise BadInput("bad_image", f"compressed image cannot be decoded: {exc}") from None


def decode_camera(msg: Any, width: int, height: int) -> PinholeCamera:
    """The camera of a CameraInfo, which must describe an image of ``width`` x ``height``."""
    try:
        camera = camera_info_to_camera(msg)
    except ValueError as exc:
        raise BadInput("invalid_camera_info", str(exc)) from None
    if (camera.width, camera.height) != (width, height):
        raise BadInput("size_mismatch", f"image is {width}x{height} but its CameraInfo describes "
                                        f"{camera.width}x{camera.height}")
    return camera


def _mono8(name: str, msg: Any, camera: PinholeCamera, params: Mapping[str, Any]) -> np.ndarray:
    if msg.encoding not in ("mono8", "8UC1"):
        raise BadInput(f"{name}_encoding", f"{name} must be mono8, got {msg.encoding!r}")
    try:
        pixels = image_to_numpy(msg)
    except ValueError as exc:
        raise BadInput(f"bad_{name}", f"{name} buffer inconsistent: {exc}") from None
    if pixels.shape != (camera.height, camera.width):
        raise BadInput(f"{name}_size_mismatch", f"{name} is {pixels.shape[1]}x{pixels.shape[0]}, "
                                                f"image is {camera.width}x{camera.height}")
    return pixels


def _keypoints(name: str, msg: Any, camera: PinholeCamera, params: Mapping[str, Any]) -> np.ndarray:
    """(persons, joints, 3) u v score; non-finite values are bad input, out-of-image ones are kept
    (a joint may legitimately lie outside the image) for the algorithm to weigh by score."""
    try:
        keypoints = pointcloud2_to_keypoints(msg, params["keypoint_layout"])
    except ValueError as exc:
        raise BadInput(f"bad_{name}", f"{name} cloud does not follow the keypoint convention: {exc}") from None
    if not np.isfinite(keypoints).all():
        raise BadInput(f"non_finite_{name}", f"{name} hold NaN or infinite values")
    return keypoints


Decoder = Callable[[str, Any, PinholeCamera, Mapping[str, Any]], Any]
DECODERS: dict[str, Decoder] = {"mono8": _mono8, "keypoints": _keypoints}

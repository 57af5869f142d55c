"""Property-based fuzzing of every adapter: valid input round-trips, anything else raises ValueError only.

Messages are duck-typed objects whose fields hold what the ROS types allow (uint32 sizes, strings,
byte sequences) but with arbitrary, mostly inconsistent, values.
"""
from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any, Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from msg_adapters.camera_info import camera_info_to_camera, camera_to_camera_info
from msg_adapters.compressed import (compressed_depth_to_metres, compressed_size, compressed_to_numpy,
                                     depth_to_compressed_depth, numpy_to_compressed)
from msg_adapters.header import make_header, ns_to_stamp, stamp_to_ns
from msg_adapters.image import (image_to_depth, image_to_numpy, image_to_rgb8, numpy_to_image, pixel_format)
from msg_adapters.keypoints import keypoints_to_pointcloud2, pointcloud2_to_keypoints
from msg_adapters.markers import cube_list_marker, marker_to_numpy, sphere_list_marker, triangle_list_marker
from msg_adapters.multiarray import MULTIARRAY_TYPES, multiarray_to_numpy, numpy_to_multiarray
from msg_adapters.openpose import parse_openpose
from msg_adapters.pointcloud2 import POINTFIELD_DTYPES, numpy_to_pointcloud2, pointcloud2_to_numpy
from msg_adapters.poses import points_to_pose_array

FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
KNOWN_ENCODINGS = ["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "16UC1", "32FC1", "8UC3", "32FC3",
                   "rgb16", "16SC2", "64FC1", "bayer_rggb8", "bayer_gbrg16", "yuv422", "yuv422_yuy2"]
ENCODINGS = st.one_of(st.sampled_from(KNOWN_ENCODINGS), st.text(max_size=8))
UINT32 = st.integers(0, 2**32 - 1)
SMALL = st.integers(0, 9)
SIZE = st.one_of(SMALL, UINT32)


def raises_only_value_error(function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Result of ``function(*args, **kwargs)``, or None if it raised ValueError; anything else fails the test."""
    try:
        return function(*args, **kwargs)
    except ValueError as error:
        assert str(error) and "\n" not in str(error), "errors must be one clear line"
        return None


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal values, NaN included (compare the bytes of the native representation)."""
    return a.shape == b.shape and a.dtype == b.dtype and np.ascontiguousarray(a).tobytes() == \
        np.ascontiguousarray(b).tobytes()


@FUZZ
@given(encoding=st.sampled_from(KNOWN_ENCODINGS), height=SMALL, width=SMALL, padding=st.integers(0, 7),
       bigendian=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_consistent_images_always_round_trip(encoding: str, height: int, width: int, padding: int,
                                             bigendian: bool, seed: int) -> None:
    dtype, channels = pixel_format(encoding)
    step = width * channels * dtype.itemsize + padding
    data = np.random.default_rng(seed).integers(0, 256, height * step, dtype=np.uint8).tobytes()
    msg = SimpleNamespace(height=height, width=width, encoding=encoding, is_bigendian=int(bigendian), step=step,
                          data=data)
    pixels = image_to_numpy(msg)
    assert pixels.dtype.isnative and pixels.shape[:2] == (height, width)
    for flavor in ("rclpy", "rosbags"):
        assert same_bits(image_to_numpy(numpy_to_image(pixels, encoding, flavor=flavor)), pixels)


def mutated(msg: SimpleNamespace, mutation: tuple[str, Any] | None) -> SimpleNamespace:
    """``msg`` with one field replaced (``None``: unchanged)."""
    if mutation is not None:
        setattr(msg, *mutation)
    return msg


IMAGE_MUTATIONS = st.one_of(
    st.none(), st.tuples(st.sampled_from(["height", "width", "step"]), SIZE), st.tuples(st.just("encoding"), ENCODINGS),
    st.tuples(st.just("is_bigendian"), st.integers(0, 255)), st.tuples(st.just("data"), st.binary(max_size=64)))


@FUZZ
@given(encoding=st.sampled_from(KNOWN_ENCODINGS), height=SMALL, width=SMALL, mutation=IMAGE_MUTATIONS)
def test_garbage_images_raise_value_error_only(encoding: str, height: int, width: int,
                                               mutation: tuple[str, Any] | None) -> None:
    dtype, channels = pixel_format(encoding)
    step = width * channels * dtype.itemsize
    msg = mutated(SimpleNamespace(height=height, width=width, encoding=encoding, is_bigendian=0, step=step,
                                  data=bytes(height * step)), mutation)
    for read in (image_to_numpy, image_to_rgb8, image_to_depth):
        result = raises_only_value_error(read, msg)
        if result is not None:
            assert result.shape[:2] == (msg.height, msg.width)


FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
CAMERA_MATRICES = st.one_of(
    st.lists(FLOATS, min_size=9, max_size=9),
    st.tuples(FLOATS, FLOATS, FLOATS, FLOATS).map(lambda f: [f[0], 0.0, f[2], 0.0, f[1], f[3], 0.0, 0.0, 1.0]),
    st.tuples(st.floats(1, 5000), st.floats(1, 5000)).map(lambda f: [f[0], 0.0, 300.0, 0.0, f[1], 90.0, 0, 0, 1]))
IMAGE_SIZE = st.one_of(st.integers(1, 2000), st.integers(1, 2000), st.just(0), UINT32)


@FUZZ
@given(k=CAMERA_MATRICES, distortion=st.lists(st.one_of(st.floats(-1, 1), FLOATS), max_size=8), width=IMAGE_SIZE,
       height=IMAGE_SIZE,
       roi=st.one_of(st.just((0, 0, 0, 0)), st.just((0, 0, 0, 0)), st.tuples(*[st.integers(0, 700)] * 4),
                     st.tuples(*[SIZE] * 4)),
       binning=st.one_of(st.just((0, 0)), st.tuples(st.integers(0, 4), st.one_of(st.integers(0, 4), UINT32))),
       target=st.one_of(st.none(), st.floats(0.01, 4), st.tuples(st.integers(-2, 2000), st.integers(-2, 2000))))
def test_camera_info_is_a_camera_or_a_value_error(k: list, distortion: list, width: int, height: int,
                                                  roi: tuple, binning: tuple, target: Any) -> None:
    msg = SimpleNamespace(width=width, height=height, k=k, d=distortion, p=[0.0] * 12, distortion_model="x",
                          binning_x=binning[0], binning_y=binning[1],
                          roi=SimpleNamespace(x_offset=roi[0], y_offset=roi[1], width=roi[2], height=roi[3]))
    if isinstance(target, float):  # a plausible rescale of the whole image
        target = (round(width * target), round(height * target))
    size = {} if target is None else {"width": target[0], "height": target[1]}
    camera = raises_only_value_error(camera_info_to_camera, msg, **size)
    if camera is not None:
        assert camera.width > 0 and camera.height > 0 and np.isfinite(camera.K).all()
        back = camera_info_to_camera(camera_to_camera_info(camera))
        np.testing.assert_array_equal(back.K, camera.K)


@FUZZ
@given(layout=st.lists(st.tuples(st.sampled_from(sorted(POINTFIELD_DTYPES)), st.integers(1, 3), st.integers(0, 3)),
                       min_size=1, max_size=5),
       trailing=st.integers(0, 5), height=st.integers(1, 3), width=SMALL, row_padding=st.integers(0, 9),
       bigendian=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_consistent_clouds_always_round_trip(layout: list, trailing: int, height: int, width: int,
                                             row_padding: int, bigendian: bool, seed: int) -> None:
    fields, offset = [], 0
    for number, (datatype, count, gap) in enumerate(layout):
        offset += gap
        fields.append(SimpleNamespace(name=f"f{number}", offset=offset, datatype=datatype, count=count))
        offset += count * POINTFIELD_DTYPES[datatype].itemsize
    point_step, row_step = offset + trailing, width * (offset + trailing) + row_padding
    data = np.random.default_rng(seed).integers(0, 256, height * row_step, dtype=np.uint8).tobytes()
    msg = SimpleNamespace(height=height, width=width, fields=fields[::-1], is_bigendian=bigendian,
                          point_step=point_step, row_step=row_step, data=data, is_dense=False)
    points = pointcloud2_to_numpy(msg, keep_organised=True)
    assert points.shape == (height, width)
    for flavor in ("rclpy", "rosbags"):
        again = pointcloud2_to_numpy(numpy_to_pointcloud2(points, flavor=flavor), keep_organised=True)
        for field in fields:
            assert same_bits(again[field.name], points[field.name])


CLOUD_MUTATIONS = st.one_of(
    st.none(), st.tuples(st.sampled_from(["height", "width", "point_step", "row_step"]), SIZE),
    st.tuples(st.just("data"), st.binary(max_size=96)), st.tuples(st.just("is_bigendian"), st.booleans()))
FIELD_MUTATIONS = st.one_of(st.tuples(st.just("name"), st.sampled_from(["", "u", "person", "joint", "x"])),
                            st.tuples(st.sampled_from(["offset", "datatype", "count"]),
                                      st.one_of(st.integers(0, 20), UINT32)))


@FUZZ
@given(width=SMALL, mutation=CLOUD_MUTATIONS, field_mutation=st.one_of(st.none(), st.tuples(st.integers(0, 4),
                                                                                          FIELD_MUTATIONS)))
def test_garbage_clouds_raise_value_error_only(width: int, mutation: tuple[str, Any] | None,
                                               field_mutation: tuple[int, tuple[str, Any]] | None) -> None:
    msg = mutated(keypoints_to_pointcloud2(np.zeros((1, width, 3)), flavor="rosbags"), mutation)
    if field_mutation is not None:
        number, (name, value) = field_mutation
        setattr(msg.fields[number], name, value)
    points = raises_only_value_error(pointcloud2_to_numpy, msg)
    if points is not None:
        assert points.size == msg.height * msg.width
    raises_only_value_error(pointcloud2_to_keypoints, msg, "body25")


@FUZZ
@given(keypoints=st.integers(0, 3).flatmap(lambda persons: st.lists(
    st.floats(allow_nan=True, width=32), min_size=persons * 17 * 3, max_size=persons * 17 * 3).map(
        lambda values: np.array(values, np.float32).reshape(persons, 17, 3))))
def test_keypoints_round_trip(keypoints: np.ndarray) -> None:
    assert same_bits(pointcloud2_to_keypoints(keypoints_to_pointcloud2(keypoints, flavor="rosbags")), keypoints)


@FUZZ
@given(vertices=st.integers(0, 6).flatmap(lambda n: st.lists(
    st.tuples(*[st.floats(allow_nan=True, allow_infinity=True, width=32)] * 3), min_size=n, max_size=n)),
       faces=st.lists(st.tuples(*[st.integers(-1, 7)] * 3), max_size=5),
       colors=st.one_of(st.tuples(*[st.floats(width=32)] * 3), st.lists(st.tuples(*[st.integers(0, 255)] * 4))),
       size=st.floats(allow_nan=True, allow_infinity=True))
def test_markers_are_valid_or_a_value_error(vertices: list, faces: list, colors: Any, size: float) -> None:
    vertices = np.array(vertices, np.float64).reshape(-1, 3)
    faces = np.array(faces, np.int64).reshape(-1, 3)
    colors = np.array(colors, np.uint8 if isinstance(colors, list) else np.float64)
    for build in (lambda: triangle_list_marker(vertices, faces, colors),
                  lambda: cube_list_marker(vertices, size, colors, flavor="rosbags")):
        marker = raises_only_value_error(build)
        if marker is not None:
            points, point_colors = marker_to_numpy(marker)
            assert len(points) == len(point_colors)
            assert marker.type != 11 or len(points) == 3 * len(faces)
            assert np.isfinite(points).all() and ((0 <= point_colors) & (point_colors <= 1)).all()


@FUZZ
@given(encoding=st.sampled_from(["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "rgb16"]),
       height=st.integers(1, 6), width=st.integers(1, 6), seed=st.integers(0, 2**32 - 1))
def test_png_compressed_round_trips(encoding: str, height: int, width: int, seed: int) -> None:
    dtype, channels = pixel_format(encoding)
    shape = (height, width) if channels == 1 else (height, width, channels)
    info = np.iinfo(dtype)
    pixels = np.random.default_rng(seed).integers(0, info.max, size=shape, dtype=dtype, endpoint=True)
    if channels == 4:
        pixels[..., 3] = info.max  # the compressed transport drops alpha
    msg = numpy_to_compressed(pixels, encoding, codec="png")
    assert compressed_size(msg) == (width, height)
    decoded, decoded_encoding = compressed_to_numpy(msg)
    assert decoded_encoding == encoding and same_bits(decoded, pixels)


VALID_COMPRESSED = [
    numpy_to_compressed(np.arange(48, dtype=np.uint8).reshape(4, 4, 3), "rgb8", codec="png", flavor="rosbags"),
    numpy_to_compressed(np.arange(48, dtype=np.uint8).reshape(4, 4, 3), "bgr8", codec="jpeg", flavor="rosbags"),
    numpy_to_compressed(np.arange(16, dtype=np.uint16).reshape(4, 4) * 999, "mono16", codec="png", flavor="rosbags"),
    depth_to_compressed_depth(np.linspace(0.5, 20, 16).reshape(4, 4), flavor="rosbags"),
    depth_to_compressed_depth(np.linspace(0.5, 20, 16).reshape(4, 4), encoding="16UC1", flavor="rosbags"),
]


@st.composite
def compressed_messages(draw: st.DrawFn) -> SimpleNamespace:
    """A valid compressed message, perhaps truncated, with one byte changed, or with another format string."""
    valid = draw(st.sampled_from(VALID_COMPRESSED))
    data = bytearray(valid.data.tobytes())
    damage = draw(st.sampled_from(["none", "truncate", "byte", "format", "garbage"]))
    form = valid.format
    if damage == "truncate":
        data = data[:draw(st.integers(0, len(data)))]
    elif damage == "byte":
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    elif damage == "format":
        form = draw(st.one_of(st.sampled_from([m.format for m in VALID_COMPRESSED] + ["jpeg", "png", "rgb8; png",
                                                                                       "16SC1; png compressed bgr8"]),
                              st.text(max_size=30)))
    elif damage == "garbage":
        data = bytearray(draw(st.binary(max_size=64)))
    return SimpleNamespace(format=form, data=bytes(data))


@FUZZ
@given(msg=compressed_messages())
def test_garbage_compressed_raises_value_error_only(msg: SimpleNamespace) -> None:
    raises_only_value_error(compressed_to_numpy, msg)
    raises_only_value_error(compressed_depth_to_metres, msg)
    raises_only_value_error(compressed_size, msg)


JSON = st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
                    lambda children: st.lists(children, max_size=4) | st.dictionaries(
                        st.sampled_from(["people", "pose_keypoints_2d", "version"]), children, max_size=3),
                    max_leaves=20)


@FUZZ
@given(document=JSON, values=st.lists(st.floats(width=32), max_size=80))
def test_openpose_documents(document: Any, values: list) -> None:
    raises_only_value_error(parse_openpose, document)
    keypoints = raises_only_value_error(parse_openpose, {"people": [{"pose_keypoints_2d": values}]})
    if keypoints is not None:
        assert keypoints.shape == ((1, 25, 3) if values else (0, 25, 3))
    json.dumps(document)  # the strategy only builds what json could hold


@FUZZ
@given(ns=st.integers(-(2**80), 2**80))
def test_stamps_round_trip_or_refuse(ns: int) -> None:
    stamp = raises_only_value_error(ns_to_stamp, ns, "rosbags")
    if stamp is not None:
        assert stamp_to_ns(stamp) == ns and 0 <= stamp.nanosec < 10**9


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
def test_headers_of_both_flavors(flavor: str) -> None:
    header = make_header(-1, "cam", flavor)
    assert stamp_to_ns(header.stamp) == -1 and (header.stamp.sec, header.stamp.nanosec) == (-1, 999_999_999)


@FUZZ
@given(shape=st.lists(st.integers(0, 4), max_size=4), dtype=st.sampled_from(sorted(MULTIARRAY_TYPES, key=str)),
       dims=st.lists(st.tuples(SIZE, SIZE), max_size=4), offset=SIZE, data=st.lists(st.integers(0, 255), max_size=40))
def test_multiarrays_round_trip_or_raise_value_error(shape: list, dtype: np.dtype, dims: list, offset: int,
                                                     data: list) -> None:
    values = np.arange(int(np.prod(shape)), dtype=dtype).reshape(shape)
    assert same_bits(multiarray_to_numpy(numpy_to_multiarray(values, flavor="rosbags")).reshape(shape), values)
    layout = SimpleNamespace(dim=[SimpleNamespace(label="", size=s, stride=t) for s, t in dims], data_offset=offset)
    result = raises_only_value_error(multiarray_to_numpy, SimpleNamespace(layout=layout, data=bytes(data)))
    if result is not None and dims:
        assert list(result.shape) == [s for s, _ in dims]


@FUZZ
@given(data=st.data(), dtype=hnp.nested_dtypes(max_itemsize=64).filter(lambda d: d.names is not None),
       shape=st.sampled_from([(0,), (3,), (2, 2)]))
def test_any_structured_array_becomes_a_cloud_or_a_value_error(data: st.DataObject, dtype: np.dtype,
                                                               shape: tuple[int, ...]) -> None:
    points = data.draw(hnp.arrays(dtype, shape))
    msg = raises_only_value_error(numpy_to_pointcloud2, points, flavor="rosbags")
    if msg is not None:
        back = pointcloud2_to_numpy(msg, keep_organised=True).reshape(points.shape)
        for name in dtype.names:  # a (1,) sub-array comes back as a scalar field (PointField count 1)
            expected = points[name].astype(points[name].dtype.newbyteorder("="))
            assert same_bits(back[name].reshape(expected.shape), expected)


@FUZZ
@given(pixels=hnp.arrays(st.one_of(st.sampled_from(["u1", "u2", "<f4", ">f4", "i2", ">u2", "f8"]),
                                   hnp.scalar_dtypes()),
                         st.one_of(hnp.array_shapes(min_dims=2, max_dims=2, max_side=4),
                                   st.tuples(st.integers(0, 3), st.integers(0, 3), st.integers(1, 4)),
                                   hnp.array_shapes(min_dims=0, max_dims=4, max_side=4))),
       encoding=st.one_of(st.none(), st.sampled_from(KNOWN_ENCODINGS)))
def test_any_array_becomes_an_image_or_a_value_error(pixels: np.ndarray, encoding: str | None) -> None:
    msg = raises_only_value_error(numpy_to_image, pixels, encoding, flavor="rosbags")
    if msg is not None:
        expected = pixels.astype(pixels.dtype.newbyteorder("="))  # (H, W, 1) comes back as (H, W)
        assert same_bits(image_to_numpy(msg).reshape(pixels.shape), expected)
    raises_only_value_error(numpy_to_compressed, pixels, encoding or "rgb8", codec="png")


@FUZZ
@given(values=hnp.arrays(st.one_of(st.sampled_from(["f4", "f8", "u1", ">f4"]), hnp.scalar_dtypes()),
                         st.one_of(st.tuples(st.integers(0, 2), st.sampled_from([17, 25]), st.just(3)),
                                   hnp.array_shapes(min_dims=1, max_dims=3, max_side=5))))
def test_any_array_becomes_keypoints_markers_poses_or_a_value_error(values: np.ndarray) -> None:
    msg = raises_only_value_error(keypoints_to_pointcloud2, values, flavor="rosbags")
    if msg is not None and values.shape[1] in (17, 25):
        layout_name = "coco17" if values.shape[1] == 17 else "body25"
        with np.errstate(over="ignore"):
            expected = values.astype(np.float32)
        assert same_bits(pointcloud2_to_keypoints(msg, layout_name), expected)
    points = values.reshape(-1, 3) if values.size % 3 == 0 else values
    raises_only_value_error(points_to_pose_array, points, flavor="rosbags")
    raises_only_value_error(sphere_list_marker, points, 0.1, values.reshape(-1)[:3] if values.size >= 3 else values)

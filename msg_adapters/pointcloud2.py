"""sensor_msgs/PointCloud2 <-> numpy structured arrays with arbitrary fields.

Reading honours every PointField datatype, ``count`` > 1 (a sub-array field), padding inside
``point_step``, ``row_step`` padding, ``is_bigendian`` and organised (height > 1) clouds. Writing keeps
the array's field offsets and item size (so padded layouts round-trip) and is little-endian.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.buffers import byte_view
from msg_adapters.factory import make
from msg_adapters.header import convert_header

# sensor_msgs/PointField datatype constants -> numpy element type
POINTFIELD_DTYPES: dict[int, np.dtype] = {
    1: np.dtype("i1"), 2: np.dtype("u1"), 3: np.dtype("i2"), 4: np.dtype("u2"),
    5: np.dtype("i4"), 6: np.dtype("u4"), 7: np.dtype("f4"), 8: np.dtype("f8"),
}
_DATATYPES: dict[np.dtype, int] = {dtype: code for code, dtype in POINTFIELD_DTYPES.items()}
_MAX_POINT_STEP = 2**31 - 1  # numpy item sizes are C ints


def fields_to_dtype(fields: Any, point_step: int, is_bigendian: bool = False) -> np.dtype:
    """Structured dtype (item size ``point_step``) of a list of PointFields; ``ValueError`` if inconsistent."""
    if point_step > _MAX_POINT_STEP:
        raise ValueError(f"PointCloud2 point_step {point_step} exceeds {_MAX_POINT_STEP} bytes")
    names, formats, offsets = [], [], []
    for field in fields:
        name, offset, datatype, count = str(field.name), int(field.offset), int(field.datatype), int(field.count)
        if datatype not in POINTFIELD_DTYPES:
            raise ValueError(f"PointField {name!r} has unknown datatype {datatype}")
        if not name or name in names:
            raise ValueError(f"PointField names must be unique and non-empty, got {name!r}")
        if count < 1 or offset < 0:
            raise ValueError(f"PointField {name!r} has count {count} and offset {offset}")
        element = POINTFIELD_DTYPES[datatype].newbyteorder(">" if is_bigendian else "<")
        if offset + count * element.itemsize > point_step:
            raise ValueError(f"PointField {name!r} ends at byte {offset + count * element.itemsize}, "
                             f"beyond point_step {point_step}")
        names.append(name)
        formats.append(element if count == 1 else np.dtype((element, (count,))))
        offsets.append(offset)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step})


def pointcloud2_to_numpy(msg: Any, keep_organised: bool = False) -> np.ndarray:
    """Points of a PointCloud2 as a structured array: (height*width,), or (height, width) if ``keep_organised``.

    The result is a read-only view of the message buffer when the cloud is little-endian (copy it to
    write); its dtype keeps the message's offsets and ``point_step`` as item size.
    """
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    if height < 0 or width < 0:
        raise ValueError(f"PointCloud2 size {width}x{height} is negative")
    if point_step <= 0 and width > 0:
        raise ValueError(f"PointCloud2 point_step must be positive, got {point_step}")
    dtype = fields_to_dtype(msg.fields, max(point_step, 0), bool(msg.is_bigendian))
    if row_step < width * point_step:
        raise ValueError(f"PointCloud2 row_step {row_step} is smaller than width*point_step = {width * point_step}")
    data = byte_view(msg.data)
    if data.size != height * row_step:
        raise ValueError(f"PointCloud2 data has {data.size} bytes, expected height*row_step = {height * row_step}")
    if height == 0 or width == 0:
        points = np.zeros((height, width), dtype)
    else:
        points = data.reshape(height, row_step)[:, :width * point_step].view(dtype)
    if msg.is_bigendian:
        points = points.astype(dtype.newbyteorder("<"))
    else:
        points.flags.writeable = False
    return points if keep_organised else points.reshape(-1)


def numpy_to_pointcloud2(points: np.ndarray, header: Any | None = None, flavor: str = "rclpy",
                         is_dense: bool | None = None) -> Any:
    """A little-endian PointCloud2 of a structured array: (N,) unorganised or (H, W) organised.

    ``is_dense`` defaults to "no NaN/inf in any float field".
    """
    points = np.asarray(points)
    if not points.dtype.names or points.ndim not in (1, 2):
        raise ValueError(f"points must be a 1-D or 2-D structured array with fields, got {points.dtype} "
                         f"of shape {points.shape}")
    layout = points.dtype.newbyteorder("<")
    fields = [_point_field(name, layout.fields[name], flavor) for name in layout.names]
    fields.sort(key=lambda field: field.offset)
    cloud = np.ascontiguousarray(points, dtype=layout)
    height, width = (1, cloud.shape[0]) if cloud.ndim == 1 else cloud.shape
    if is_dense is None:
        is_dense = all(np.isfinite(cloud[name]).all() for name in layout.names if layout[name].base.kind == "f")
    return make("sensor_msgs/msg/PointCloud2", flavor, header=convert_header(header, flavor), height=height,
                width=width, fields=fields, is_bigendian=False, point_step=layout.itemsize,
                row_step=width * layout.itemsize, data=cloud.tobytes(), is_dense=bool(is_dense))


def _point_field(name: str, field: tuple[np.dtype, int], flavor: str) -> Any:
    dtype, offset = field[0], field[1]
    element, shape = dtype.base, dtype.shape
    code = _DATATYPES.get(element.newbyteorder("="))
    count = shape[0] if len(shape) == 1 else 1
    if code is None or len(shape) > 1 or count < 1:
        raise ValueError(f"field {name!r} of type {dtype} has no PointField datatype")
    return make("sensor_msgs/msg/PointField", flavor, name=name, offset=offset, datatype=code, count=count)


def xyz_to_pointcloud2(xyz: np.ndarray, header: Any | None = None, flavor: str = "rclpy",
                       **channels: np.ndarray) -> Any:
    """PointCloud2 with float32 ``x y z`` from (N, 3) or (H, W, 3) ``xyz`` plus one field per extra channel.

    ``xyz_to_pointcloud2(points, header, label=labels_uint8, density=density_f32)`` packs the fields in
    that order with the channels' own dtypes.
    """
    xyz = np.asarray(xyz)
    if xyz.ndim not in (2, 3) or xyz.shape[-1] != 3:
        raise ValueError(f"xyz must have shape (N, 3) or (H, W, 3), got {xyz.shape}")
    shape = xyz.shape[:-1]
    columns = {axis: xyz[..., i].astype(np.float32) for i, axis in enumerate("xyz")}
    for name, values in channels.items():
        values = np.asarray(values)
        if values.shape != shape:
            raise ValueError(f"channel {name!r} has shape {values.shape}, expected {shape}")
        columns[name] = values
    points = np.empty(shape, [(name, values.dtype) for name, values in columns.items()])
    for name, values in columns.items():
        points[name] = values
    return numpy_to_pointcloud2(points, header, flavor)


def pointcloud2_to_xyz(msg: Any, keep_organised: bool = False) -> np.ndarray:
    """(N, 3) (or (H, W, 3)) array of the ``x y z`` fields of a PointCloud2, in their common float type."""
    points = pointcloud2_to_numpy(msg, keep_organised)
    unusable = [axis for axis in "xyz" if axis not in (points.dtype.names or ()) or points.dtype[axis].shape]
    if unusable:
        raise ValueError(f"PointCloud2 has no scalar field(s) {unusable}")
    dtype = np.result_type(np.float32, *(points.dtype[axis] for axis in "xyz"))
    return np.stack([points[axis].astype(dtype) for axis in "xyz"], axis=-1)

"""ROS message <-> numpy adapters: pure functions, no node, no rclpy import (message classes load lazily).

Reading functions duck-type (attributes only), so they accept rclpy messages, rosbags typestore messages
or anything shaped like them. Building functions take ``flavor="rclpy"`` (default) or ``"rosbags"``.
Every malformed input raises ``ValueError`` with one clear line.

- header: ``stamp_to_ns``, ``ns_to_stamp``, ``make_header``, ``convert_header``
- image: ``image_to_numpy``, ``numpy_to_image``, ``image_to_rgb8``, ``to_rgb8``, ``image_to_depth``,
  ``depth_to_image``, ``depth_to_metres``, ``metres_to_depth``, ``pixel_format``, ``infer_encoding``
- camera_info: ``camera_info_to_camera`` (ROI, binning, rescale), ``camera_to_camera_info``, ``rescaled``
- factory: ``make(msgtype, flavor, **fields)``, ``flavor_of``
- keypoint_layouts: ``COCO17``, ``BODY25``, ``layout``
"""
from msg_adapters.camera_info import camera_info_to_camera, camera_to_camera_info, rescaled
from msg_adapters.factory import flavor_of, make
from msg_adapters.header import convert_header, make_header, ns_to_stamp, stamp_to_ns
from msg_adapters.image import (depth_to_image, depth_to_metres, image_to_depth, image_to_numpy, image_to_rgb8,
                                infer_encoding, metres_to_depth, numpy_to_image, pixel_format, to_rgb8)

__all__ = [
    "camera_info_to_camera", "camera_to_camera_info", "convert_header", "depth_to_image", "depth_to_metres",
    "flavor_of", "image_to_depth", "image_to_numpy", "image_to_rgb8", "infer_encoding", "make", "make_header",
    "metres_to_depth", "ns_to_stamp", "numpy_to_image", "pixel_format", "rescaled", "stamp_to_ns", "to_rgb8",
]

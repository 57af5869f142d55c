"""ROS message <-> numpy adapters: pure functions, no node, no rclpy import (message classes load lazily).

Reading functions duck-type (attributes only), so they accept rclpy messages, rosbags typestore messages
or anything shaped like them. Building functions take ``flavor="rclpy"`` (default) or ``"rosbags"``; all
of them go through ``factory.make``. Every malformed input raises ``ValueError`` with one clear line.

- header: ``stamp_to_ns``, ``ns_to_stamp``, ``make_header``, ``convert_header``
- image: ``image_to_numpy``, ``numpy_to_image``, ``image_to_rgb8``, ``to_rgb8``, ``image_to_depth``,
  ``depth_to_image``, ``depth_to_metres``, ``metres_to_depth``, ``pixel_format``, ``infer_encoding``
- compressed: ``compressed_to_numpy``, ``compressed_to_rgb8``, ``numpy_to_compressed``,
  ``compressed_depth_to_metres``, ``depth_to_compressed_depth``, ``parse_format``
- camera_info: ``camera_info_to_camera`` (ROI, binning, rescale), ``camera_to_camera_info``, ``rescaled``
- pointcloud2: ``pointcloud2_to_numpy``, ``numpy_to_pointcloud2``, ``xyz_to_pointcloud2``,
  ``pointcloud2_to_xyz``, ``fields_to_dtype``
- markers: ``triangle_list_marker``, ``sphere_list_marker``, ``cube_list_marker``, ``delete_all_marker``,
  ``marker_array``, ``marker_to_numpy``, ``rgba_colors``
- poses: ``points_to_pose_array``, ``pose_array_to_points`` (joints as geometry_msgs/PoseArray)
- multiarray: ``numpy_to_multiarray``, ``multiarray_to_numpy`` (std_msgs/*MultiArray, e.g. label grids)
- keypoints: ``keypoints_to_pointcloud2``, ``pointcloud2_to_keypoints``, ``convert_layout``
- openpose: ``read_openpose_json``, ``read_openpose_folder``, ``parse_openpose``
- factory: ``make(msgtype, flavor, **fields)``, ``make_many``, ``flavor_of``
- keypoint_layouts: ``COCO17``, ``BODY25``, ``layout``
"""
from msg_adapters.camera_info import camera_info_to_camera, camera_to_camera_info, rescaled
from msg_adapters.compressed import (compressed_depth_to_metres, compressed_to_numpy, compressed_to_rgb8,
                                     depth_to_compressed_depth, numpy_to_compressed, parse_format)
from msg_adapters.factory import flavor_of, make, make_many
from msg_adapters.header import convert_header, make_header, ns_to_stamp, stamp_to_ns
from msg_adapters.image import (depth_to_image, depth_to_metres, image_to_depth, image_to_numpy, image_to_rgb8,
                                infer_encoding, metres_to_depth, numpy_to_image, pixel_format, to_rgb8)
from msg_adapters.keypoints import convert_layout, keypoints_to_pointcloud2, pointcloud2_to_keypoints
from msg_adapters.markers import (cube_list_marker, delete_all_marker, marker_array, marker_to_numpy, rgba_colors,
                                  sphere_list_marker, triangle_list_marker)
from msg_adapters.multiarray import multiarray_to_numpy, numpy_to_multiarray
from msg_adapters.openpose import parse_openpose, read_openpose_folder, read_openpose_json
from msg_adapters.pointcloud2 import (fields_to_dtype, numpy_to_pointcloud2, pointcloud2_to_numpy,
                                      pointcloud2_to_xyz, xyz_to_pointcloud2)
from msg_adapters.poses import points_to_pose_array, pose_array_to_points

__all__ = [
    "camera_info_to_camera", "camera_to_camera_info", "compressed_depth_to_metres", "compressed_to_numpy",
    "compressed_to_rgb8", "convert_header", "convert_layout", "cube_list_marker", "delete_all_marker",
    "depth_to_compressed_depth", "depth_to_image", "depth_to_metres", "fields_to_dtype", "flavor_of",
    "image_to_depth", "image_to_numpy", "image_to_rgb8", "infer_encoding", "keypoints_to_pointcloud2", "make",
    "make_header", "make_many", "marker_array", "marker_to_numpy", "metres_to_depth", "multiarray_to_numpy",
    "ns_to_stamp", "numpy_to_compressed", "numpy_to_image", "numpy_to_multiarray", "numpy_to_pointcloud2",
    "parse_format", "parse_openpose", "pixel_format", "pointcloud2_to_keypoints", "pointcloud2_to_numpy",
    "pointcloud2_to_xyz", "points_to_pose_array", "pose_array_to_points", "read_openpose_folder",
    "read_openpose_json", "rescaled", "rgba_colors", "sphere_list_marker", "stamp_to_ns", "to_rgb8",
    "triangle_list_marker", "xyz_to_pointcloud2",
]

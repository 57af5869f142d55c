"""Indoor sequences as rosbag2 MCAP (zstd chunks), and the ``bags/indoor_sit`` sample bag.

All in ``camera_optical_frame``, stamps = image stamps.  Per frame:

- ``/camera/image_raw`` (rgb8), ``/camera/camera_info``, ``/camera/person_mask`` (mono8, 255 = visible person),
  ``/camera/keypoints`` (PointCloud2 ``u v score`` float32, ``person joint`` uint16; COCO-17, detector-like);
- ``/gt/depth`` (32FC1 z metres), ``/gt/semantic`` (mono8, ``labels.INDOOR_CLASSES`` ids, 9 = person);
- ``/gt/body_vertices`` (PointCloud2 ``x y z`` float32, ``person`` uint16; all mesh vertices, person by person),
  ``/gt/body_joints`` (``x y z``, ``person joint`` uint16; skeleton joints of ``mono3d_ros.body.JOINTS``),
  ``/gt/body_keypoints3d`` (same fields; the 23 ``mono3d_ros.body.LANDMARKS``, COCO-17 first),
  ``/gt/body_contacts`` (``x y z``, ``person`` uint16, ``vertex`` uint32: body vertices within the contact
  distance of the deformed scene);
- ``/gt/scene_vertices`` (``x y z`` float32, ``vertex`` uint32): the deformed positions of the scene vertices
  that moved this frame (all others are where ``/gt/scene_mesh_vertices`` has them; rigid classes never move).

Once, at the first stamp, on transient-local (latched) topics: ``/gt/scene_mesh_vertices`` (PointCloud2
``x y z nx ny nz`` float32, ``label`` uint8 (``INDOOR_CLASSES``), ``instance`` uint16) and
``/gt/scene_mesh_faces`` (PointCloud2 ``v0 v1 v2`` uint32): the undeformed scan mesh in the camera frame.
Two compact clouds rather than a Marker TRIANGLE_LIST, which would be ~10x larger (3 float64 points per face).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from tqdm import tqdm

from mono3d_ros.bag.writer import BagWriter
from mono3d_ros.sim.indoor_config import CameraConfig, MotionConfig, RoomConfig, SequenceConfig
from mono3d_ros.sim.indoor_sequence import IndoorFrame, IndoorSequence, generate
from msg_adapters.camera_info import camera_to_camera_info
from msg_adapters.header import make_header
from msg_adapters.image import depth_to_image, numpy_to_image
from msg_adapters.keypoints import keypoints_to_pointcloud2
from msg_adapters.pointcloud2 import numpy_to_pointcloud2, xyz_to_pointcloud2
from msg_adapters.scene_mesh import SCENE_FACES_TOPIC, SCENE_VERTICES_TOPIC

FLAVOR = "rosbags"
FRAME_ID = "camera_optical_frame"
_ZERO = QosTime(0, 0)
_INFINITE = QosTime(2147483647, 4294967295)
LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, _INFINITE,
              _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)
FACE_DTYPE = np.dtype([("v0", "<u4"), ("v1", "<u4"), ("v2", "<u4")])


SAMPLE_BODY_VERTICES_EVERY = 4  # the full body mesh is the largest topic; the sample bag keeps it on every 4th frame


def sample_config() -> SequenceConfig:
    """The ``bags/indoor_sit`` sequence: room 0, one person sitting down on the sofa, 20 frames at 8 Hz, 256x144."""
    return SequenceConfig(seed=3, room=RoomConfig(room=0, deformable_spacing=0.04),
                          camera=CameraConfig(width=256, height=144),
                          motion=MotionConfig(motion="sit", frames=20, fps=8.0))


def write_sample_bag(path: Path) -> None:
    """Write the short indoor sit-down sample bag (:func:`sample_config`, about 4.5 MB) to the new folder ``path``.

    To stay small it carries ``/gt/body_vertices`` on every 4th frame and the last one only (all other topics on
    every frame); bags made with ``mono3d sim indoor`` carry it on every frame.
    """
    write_bag(generate(sample_config()), path, body_vertices_every=SAMPLE_BODY_VERTICES_EVERY)


def _person_cloud(points: list[np.ndarray], header: Any, **extra: list[np.ndarray]) -> Any:
    """PointCloud2 of the points of every person, with a ``person`` id and optional extra per-point channels."""
    xyz = np.concatenate(points).astype(np.float32)
    person = np.concatenate([np.full(len(p), k, np.uint16) for k, p in enumerate(points)])
    channels = {name: np.concatenate(values) for name, values in extra.items()}
    return xyz_to_pointcloud2(xyz, header, FLAVOR, person=person, **channels)


def _joint_ids(points: list[np.ndarray]) -> list[np.ndarray]:
    return [np.arange(len(p), dtype=np.uint16) for p in points]


def scene_mesh_messages(seq: IndoorSequence, header: Any) -> tuple[Any, Any]:
    """(vertices cloud, faces cloud) of the undeformed scene mesh in the camera frame."""
    vertices = seq.scene_in_camera().astype(np.float32)
    normals = (seq.scene.vertex_normals() @ seq.T_cam_room[:3, :3].T).astype(np.float32)
    cloud = xyz_to_pointcloud2(vertices, header, FLAVOR, nx=normals[:, 0], ny=normals[:, 1], nz=normals[:, 2],
                               label=seq.scene.labels.astype(np.uint8),
                               instance=seq.scene.instances.astype(np.uint16))
    faces = np.zeros(len(seq.scene.faces), FACE_DTYPE)
    faces["v0"], faces["v1"], faces["v2"] = seq.scene.faces.T.astype(np.uint32)
    return cloud, numpy_to_pointcloud2(faces, header, FLAVOR)


def frame_messages(seq: IndoorSequence, frame: IndoorFrame) -> dict[str, Any]:
    """Topic -> message of one frame."""
    header = make_header(frame.stamp_ns, FRAME_ID, FLAVOR)
    people = frame.people
    contact = [np.flatnonzero(p.contact) for p in people]
    moved = frame.scene_moved
    return {
        "/camera/image_raw": numpy_to_image(frame.rgb, "rgb8", header, FLAVOR),
        "/camera/camera_info": camera_to_camera_info(seq.camera, header, FLAVOR),
        "/camera/person_mask": numpy_to_image(frame.mask, "mono8", header, FLAVOR),
        "/camera/keypoints": keypoints_to_pointcloud2(frame.coco17, header, FLAVOR),
        "/gt/depth": depth_to_image(frame.depth, header, "32FC1", FLAVOR),
        "/gt/semantic": numpy_to_image(frame.semantic, "mono8", header, FLAVOR),
        "/gt/body_vertices": _person_cloud([p.vertices for p in people], header),
        "/gt/body_joints": _person_cloud([p.joints for p in people], header,
                                         joint=_joint_ids([p.joints for p in people])),
        "/gt/body_keypoints3d": _person_cloud([p.landmarks for p in people], header,
                                              joint=_joint_ids([p.landmarks for p in people])),
        "/gt/body_contacts": _person_cloud([p.vertices[c] for p, c in zip(people, contact)], header,
                                           vertex=[c.astype(np.uint32) for c in contact]),
        "/gt/scene_vertices": xyz_to_pointcloud2(frame.scene_vertices[moved].astype(np.float32), header, FLAVOR,
                                                 vertex=moved.astype(np.uint32)),
    }


def write_bag(seq: IndoorSequence, path: Path, progress: bool = True, body_vertices_every: int = 1) -> None:
    """Render every frame of ``seq`` into a new MCAP bag at ``path`` (``/gt/body_vertices`` on every
    ``body_vertices_every``-th frame and the last)."""
    with BagWriter(path, compress=True) as bag:
        for frame in tqdm(seq.frames(), total=seq.num_frames, desc=f"indoor -> {path.name}", disable=not progress):
            if frame.index == 0:
                vertices, faces = scene_mesh_messages(seq, make_header(frame.stamp_ns, FRAME_ID, FLAVOR))
                bag.add_topic(SCENE_VERTICES_TOPIC, vertices.__msgtype__, [LATCHED])
                bag.add_topic(SCENE_FACES_TOPIC, faces.__msgtype__, [LATCHED])
                bag.write(SCENE_VERTICES_TOPIC, frame.stamp_ns, vertices)
                bag.write(SCENE_FACES_TOPIC, frame.stamp_ns, faces)
            messages = frame_messages(seq, frame)
            if frame.index % body_vertices_every and frame.index != seq.num_frames - 1:
                del messages["/gt/body_vertices"]
            for topic, msg in messages.items():
                bag.write(topic, frame.stamp_ns, msg)

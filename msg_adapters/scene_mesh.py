"""The scan mesh as two latched PointCloud2 messages (the indoor bags' convention) -> numpy mesh arrays.

A light module on purpose: the demo and tests decode the mesh without importing the simulator (and torch).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.pointcloud2 import pointcloud2_to_numpy

SCENE_VERTICES_TOPIC, SCENE_FACES_TOPIC = "/gt/scene_mesh_vertices", "/gt/scene_mesh_faces"


def scene_mesh_from_messages(vertices_msg: Any, faces_msg: Any) -> dict[str, np.ndarray]:
    """Decode the latched scene mesh: ``vertices`` (V, 3), ``normals`` (V, 3), ``labels`` (V,), ``instances`` (V,),
    ``faces`` (F, 3), camera frame."""
    v = pointcloud2_to_numpy(vertices_msg)
    f = pointcloud2_to_numpy(faces_msg)
    return {
        "vertices": np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64),
        "normals": np.stack([v["nx"], v["ny"], v["nz"]], axis=1).astype(np.float64),
        "labels": np.asarray(v["label"], dtype=np.uint8),
        "instances": np.asarray(v["instance"], dtype=np.int32),
        "faces": np.stack([f["v0"], f["v1"], f["v2"]], axis=1).astype(np.int64),
    }

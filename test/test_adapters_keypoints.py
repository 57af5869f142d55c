"""Keypoint PointCloud2 convention round trips, layout conversion and the OpenPose JSON reader."""
from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from msg_adapters.header import make_header, stamp_to_ns
from msg_adapters.keypoint_layouts import BODY25, COCO17
from msg_adapters.keypoints import convert_layout, keypoints_to_pointcloud2, pointcloud2_to_keypoints
from msg_adapters.openpose import OPENPOSE_COCO18, parse_openpose, read_openpose_folder, read_openpose_json
from msg_adapters.pointcloud2 import numpy_to_pointcloud2

RNG = np.random.default_rng(2)


def random_keypoints(persons: int, joints: int) -> np.ndarray:
    keypoints = RNG.uniform(0, 640, size=(persons, joints, 3)).astype(np.float32)
    keypoints[..., 2] = RNG.random((persons, joints))
    return keypoints


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
@pytest.mark.parametrize("layout_name, joints", [("coco17", 17), ("body25", 25)])
def test_round_trip(layout_name: str, joints: int, flavor: str) -> None:
    keypoints = random_keypoints(3, joints)
    msg = keypoints_to_pointcloud2(keypoints, make_header(77, "camera_optical_frame", flavor), flavor)
    assert [(f.name, f.datatype) for f in msg.fields] == [("u", 7), ("v", 7), ("score", 7), ("person", 4),
                                                          ("joint", 4)]
    assert msg.width == 3 * joints and stamp_to_ns(msg.header.stamp) == 77
    np.testing.assert_array_equal(pointcloud2_to_keypoints(msg, layout_name), keypoints)


def test_no_persons() -> None:
    msg = keypoints_to_pointcloud2(np.zeros((0, 17, 3)))
    assert pointcloud2_to_keypoints(msg).shape == (0, 17, 3)


def test_sparse_cloud_from_another_publisher() -> None:
    """A publisher may send only detected joints, in any order, with other float types."""
    points = np.array([(7, 3, 10.0, 20.0, 0.9), (2, 0, 1.0, 2.0, 0.5), (7, 16, 5.0, 6.0, 0.8)],
                      [("person", "<u2"), ("joint", "<u2"), ("u", "<f8"), ("v", "<f8"), ("score", "<f4")])
    keypoints = pointcloud2_to_keypoints(numpy_to_pointcloud2(points))
    assert keypoints.shape == (2, 17, 3)  # persons 2 and 7, in id order
    np.testing.assert_allclose(keypoints[0, 0], [1, 2, 0.5])
    np.testing.assert_allclose(keypoints[1, 3], [10, 20, 0.9])
    np.testing.assert_allclose(keypoints[1, 16], [5, 6, 0.8])
    assert keypoints[1, 5, 2] == 0 and keypoints[0, 3, 2] == 0


def test_bad_keypoint_clouds() -> None:
    with pytest.raises(ValueError, match="out of range for layout coco17"):
        pointcloud2_to_keypoints(keypoints_to_pointcloud2(random_keypoints(1, 25)), "coco17")
    with pytest.raises(ValueError, match="lacks scalar field"):
        pointcloud2_to_keypoints(numpy_to_pointcloud2(np.zeros(3, [("u", "f4"), ("v", "f4")])))
    with pytest.raises(ValueError, match=r"lacks scalar field\(s\) \['u'\]"):
        pointcloud2_to_keypoints(numpy_to_pointcloud2(np.zeros(3, [("u", "f4", (2,)), ("v", "f4"), ("score", "f4"),
                                                                   ("person", "u2"), ("joint", "u2")])))
    with pytest.raises(ValueError, match="unknown keypoint layout"):
        pointcloud2_to_keypoints(keypoints_to_pointcloud2(random_keypoints(1, 17)), "halpe")
    with pytest.raises(ValueError, match="persons, joints, 3"):
        keypoints_to_pointcloud2(np.zeros((17, 3)))


def test_convert_body25_to_coco17_by_name() -> None:
    body25 = random_keypoints(2, 25)
    coco = convert_layout(body25, BODY25, COCO17)
    for j, name in enumerate(COCO17):
        np.testing.assert_array_equal(coco[:, j], body25[:, BODY25.index(name)])
    back = convert_layout(coco, COCO17, BODY25)
    assert (back[:, BODY25.index("neck"), 2] == 0).all()  # COCO-17 has no neck
    with pytest.raises(ValueError, match="source layout"):
        convert_layout(body25, COCO17, BODY25)


def openpose_document(people: list[np.ndarray]) -> dict:
    return {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": p.ravel().tolist(),
                                        "face_keypoints_2d": [], "hand_left_keypoints_2d": []} for p in people]}


def test_read_body25_file(tmp_path: Path) -> None:
    people = [random_keypoints(1, 25)[0], random_keypoints(1, 25)[0]]
    path = tmp_path / "frame_000000000000_keypoints.json"
    path.write_text(json.dumps(openpose_document(people)))
    np.testing.assert_allclose(read_openpose_json(path), np.stack(people), rtol=1e-6)
    coco = read_openpose_json(path, "coco17")
    np.testing.assert_allclose(coco[1, COCO17.index("left_ankle")], people[1][BODY25.index("left_ankle")], rtol=1e-6)


def test_openpose_coco18_model_converts_to_coco17() -> None:
    person = random_keypoints(1, 18)[0]
    coco = parse_openpose(openpose_document([person]), "coco17")[0]
    for j, name in enumerate(COCO17):
        np.testing.assert_allclose(coco[j], person[OPENPOSE_COCO18.index(name)])


def test_openpose_before_1_2_key_name() -> None:
    person = random_keypoints(1, 25)[0]
    np.testing.assert_allclose(parse_openpose({"people": [{"pose_keypoints": person.ravel().tolist()}]})[0], person)


def test_people_without_body_keypoints_are_skipped() -> None:
    document = {"people": [{"pose_keypoints_2d": []}, {"pose_keypoints_2d": [0.0] * 75}]}
    assert parse_openpose(document).shape == (1, 25, 3)
    assert parse_openpose({"people": []}, "coco17").shape == (0, 17, 3)


def test_folder_in_frame_order(tmp_path: Path) -> None:
    for frame in (2, 0, 1):
        person = np.full((25, 3), frame, np.float32)
        (tmp_path / f"clip_{frame:012d}_keypoints.json").write_text(json.dumps(openpose_document([person])))
    frames = read_openpose_folder(tmp_path)
    assert [name for name, _ in frames] == [f"clip_{i:012d}_keypoints" for i in range(3)]
    assert [float(k[0, 0, 0]) for _, k in frames] == [0.0, 1.0, 2.0]


@pytest.mark.parametrize("text, message", [
    ("{not json", "cannot read OpenPose file"),
    ("[1, 2]", "top-level 'people'"),
    ('{"people": [{"face_keypoints_2d": []}]}', "no 'pose_keypoints_2d'"),
    ('{"people": [{"pose_keypoints_2d": [1, 2, 3, 4]}]}', "has 4 values"),
    ('{"people": [{"pose_keypoints_2d": [[1, 2]' + ', 1' * 50 + ']}]}', "non-numeric"),
])
def test_bad_files_raise_value_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_openpose_json(path)


def test_missing_file_and_folder() -> None:
    with pytest.raises(ValueError, match="cannot read"):
        read_openpose_json("/nonexistent/keypoints.json")
    with pytest.raises(ValueError, match="does not exist"):
        read_openpose_folder("/nonexistent")


def test_duck_typed_cloud() -> None:
    """Reading needs only attributes, so a hand-made object works like a message."""
    msg = keypoints_to_pointcloud2(random_keypoints(1, 17), flavor="rosbags")
    duck = SimpleNamespace(**{name: getattr(msg, name) for name in
                              ("height", "width", "fields", "is_bigendian", "point_step", "row_step", "data")})
    assert pointcloud2_to_keypoints(duck).shape == (1, 17, 3)

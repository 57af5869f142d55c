"""What the node tests share: a listener node, a node under test in a subprocess, bag messages, replay.

The fixtures built on these (``listener``, ``start_node``) are in ``conftest.py``.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mono3d_ros.camera import PinholeCamera
from msg_adapters.camera_info import camera_to_camera_info
from msg_adapters.factory import make
from msg_adapters.header import make_header
from msg_adapters.image import numpy_to_image

TEST_DIR = Path(__file__).parent
W, H = 32, 24
START = 1_700_000_000_000_000_000
PERIOD = 50_000_000  # 20 Hz
IMAGE, INFO = "/camera/image_raw", "/camera/camera_info"
CAMERA = PinholeCamera.from_fov(W, H, 30.0)


def frame_messages(i: int, image: Any = None, info: Any = "good") -> list[tuple[str, int, Any]]:
    """Messages of frame ``i``: a good rgb8 image unless ``image`` is given, and its CameraInfo."""
    stamp = START + i * PERIOD
    header = make_header(stamp, "camera_optical_frame", "rosbags")
    if image is None:
        image = numpy_to_image(np.full((H, W, 3), (10 * i) % 256, np.uint8), "rgb8", header, "rosbags")
    out = [(IMAGE, stamp, image)]
    if info == "good":
        out.append((INFO, stamp + 1000, camera_to_camera_info(CAMERA, header, "rosbags")))
    elif info is not None:
        out.append((INFO, stamp + 1000, info))
    return out


def bad_input_messages() -> tuple[list, list[int]]:
    """Frames 0-1 without CameraInfo, 2-5 good, 6-11 each bad in its own way, 12-16 good again."""
    msgs: list = []
    hdr = lambda i: make_header(START + i * PERIOD, "camera_optical_frame", "rosbags")  # noqa: E731
    for i in range(17):
        if i < 2:
            msgs += frame_messages(i, info=None)
        elif i == 6:
            msgs += frame_messages(i, make("sensor_msgs/msg/Image", "rosbags", header=hdr(i), height=H, width=W,
                                   encoding="yuv422_weird", step=W * 2, data=np.zeros(H * W * 2, np.uint8)))
        elif i == 7:
            small = PinholeCamera.from_fov(W // 2, H // 2, 15.0)
            msgs += frame_messages(i, info=camera_to_camera_info(small, hdr(i), "rosbags"))
        elif i == 8:
            msgs += frame_messages(i, info=make("sensor_msgs/msg/CameraInfo", "rosbags", header=hdr(i)))  # all zeros
        elif i == 9:
            nan = np.full((H, W), np.nan, np.float32)
            msgs += frame_messages(i, numpy_to_image(nan, "32FC1", hdr(i), "rosbags"))
        elif i == 10:
            msgs += frame_messages(i, make("sensor_msgs/msg/Image", "rosbags", header=hdr(i), encoding="rgb8"))
        elif i == 11:  # above the test's max_image_pixels of 2000
            msgs += frame_messages(i, numpy_to_image(np.zeros((H * 2, W * 2, 3), np.uint8), "rgb8", hdr(i), "rosbags"))
        else:
            msgs += frame_messages(i)
    good = [START + i * PERIOD for i in list(range(2, 6)) + list(range(12, 17))]
    return msgs, good


class Listener:
    """An rclpy node in its own context, spinning in a thread, keeping every message per topic."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("test_listener", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages: dict[str, list] = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # context shut down while spinning
                return

    def subscribe(self, msg_type: type, topic: str, latched: bool = False) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        self.messages[topic] = []
        self.node.create_subscription(msg_type, topic, self.messages[topic].append, qos)

    def wait_for(self, condition: Callable[[], bool], timeout: float = 20.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            time.sleep(0.05)
        return condition()

    def wait_for_publisher(self, topic: str) -> None:
        """Until the node under test publishes ``topic`` to us (a lazy node does no work before that)."""
        assert self.wait_for(lambda: self.node.count_publishers(topic) > 0), f"nobody publishes {topic}"

    def diagnostics(self, node_name: str) -> dict[str, str]:
        """Key/values of the newest /diagnostics status of ``node_name``."""
        for array in reversed(self.messages.get("/diagnostics", [])):
            for status in array.status:
                if status.hardware_id == f"/{node_name}":
                    return {kv.key: kv.value for kv in status.values} | {"_message": status.message}
        return {}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(timeout=5)


class NodeProcess:
    def __init__(self, executable: str, *ros_args: str, managed: bool = False) -> None:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(TEST_DIR), os.environ.get("PYTHONPATH", "")]))
        code = f"import sys; from mono3d_ros.nodes.{executable} import main; sys.exit(main())"
        flags = ["--managed"] if managed else []
        self.proc = subprocess.Popen([sys.executable, "-c", code, *flags, "--ros-args", *ros_args], env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.output = ""

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        self.output, _ = self.proc.communicate(timeout=timeout)
        return self.proc.returncode


REMAP = ("-r", f"image:={IMAGE}", "-r", f"camera_info:={INFO}", "-p", "diagnostics_period_s:=0.3")


def replay(run_mono3d: Callable, bag: Path, *extra: str) -> None:
    result = run_mono3d("replay", bag, "--wait-for-subscribers", "1", "--wait-timeout", "20", "--no-progress",
                        *extra, timeout=60)
    assert result.returncode == 0, result.stderr

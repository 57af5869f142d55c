"""The package surface: every listed function resolves and is documented; no rclpy, cheap to import."""
from __future__ import annotations

import subprocess
import sys

import msg_adapters


def test_every_export_resolves_and_is_in_the_docstring() -> None:
    for name in msg_adapters.__all__:
        assert callable(getattr(msg_adapters, name)) or name in ("COCO17", "BODY25"), name
        assert f"``{name}" in msg_adapters.__doc__, f"{name} missing from the package docstring"


def test_importing_adapters_loads_neither_rclpy_nor_opencv_until_needed() -> None:
    code = ("import sys, msg_adapters, msg_adapters.keypoint_layouts; "
            "heavy = [m for m in ('rclpy', 'cv2') if m in sys.modules]; "
            "from msg_adapters import image_to_numpy, numpy_to_compressed; "
            "print(heavy, 'cv2' in sys.modules, 'rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["[]", "True", "False"]

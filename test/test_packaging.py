"""The package is a valid ament_python package: colcon builds it and the installed entry points start."""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ("depth_tta_node", "occupancy_node", "mocap_node", "mono3d")


def _tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout
    return [f for f in out.splitlines() if (REPO / f).is_file()]


def test_package_xml_is_format3_ament_python() -> None:
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "mono3d_ros"
    assert root.find("export/build_type").text == "ament_python"
    depends = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "sensor_msgs", "visualization_msgs", "diagnostic_msgs", "std_srvs"} <= depends


def test_setup_declares_all_console_scripts() -> None:
    tree = ast.parse((REPO / "setup.py").read_text())
    text = ast.unparse(tree)
    for exe in EXECUTABLES:
        assert f"{exe} = " in text


def test_colcon_build_installs_working_entry_points(tmp_path: Path) -> None:
    colcon = Path(sys.executable).with_name("colcon")
    assert colcon.exists(), "colcon-common-extensions is pinned in requirements.txt"
    src = tmp_path / "src" / "mono3d_ros"
    for rel in _tracked_files():
        if rel.startswith(("bags/", "docs/")):
            continue  # not part of the installed package; keeps the copy small
        dst = src / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, dst)
    build = subprocess.run([str(colcon), "build", "--event-handlers", "console_cohesion-"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = tmp_path / "install" / "mono3d_ros"
    assert (prefix / "share/ament_index/resource_index/packages/mono3d_ros").exists()
    assert (prefix / "share/mono3d_ros/package.xml").exists()
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    for exe in EXECUTABLES:
        assert (prefix / "lib/mono3d_ros" / exe).exists(), f"ros2 run needs lib/mono3d_ros/{exe}"
    out = subprocess.run([sys.executable, str(prefix / "lib/mono3d_ros/mono3d"), "--help"], env=env,
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "replay" in out.stdout, out.stderr
    assert str(site) in subprocess.run(
        [sys.executable, "-c", "import mono3d_ros; print(mono3d_ros.__file__)"], env=env, cwd=tmp_path,
        capture_output=True, text=True).stdout


@pytest.mark.parametrize("path", ["requirements.txt"])
def test_requirements_are_pinned(path: str) -> None:
    for line in (REPO / path).read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            assert "==" in line, f"unpinned requirement: {line}"

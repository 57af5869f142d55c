"""Writers for the simulator's output formats; each has ``write(frame)`` and ``close()``."""
from __future__ import annotations

from pathlib import Path

from mono3d_ros.errors import UserError
from mono3d_ros.sim.driving import DriveSimulator


def make_writer(fmt: str, sim: DriveSimulator, out: Path, drive: int, date: str = "2000_01_01"):
    """The writer of format ``fmt`` ('kitti', 'sscbench' or 'bag') for ``sim`` into ``out``
    (``date``: the KITTI date folder, one per camera calibration)."""
    if fmt == "kitti":
        from mono3d_ros.sim.export_kitti import KittiWriter

        return KittiWriter(sim, out, date=date, drive=drive)
    if fmt == "sscbench":
        from mono3d_ros.sim.export_sscbench import SscbenchWriter

        return SscbenchWriter(sim, out, drive=drive)
    if fmt == "bag":
        from mono3d_ros.sim.export_bag import DriveBagWriter

        return DriveBagWriter(sim, out)
    raise UserError(f"format {fmt!r} is not available")

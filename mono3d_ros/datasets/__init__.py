"""Loaders for dataset folders on disk (simulated exports and real datasets share them)."""
from __future__ import annotations

import os
from pathlib import Path


def real_data_dir() -> Path:
    """Folder of the small real samples (``$MONO3D_REAL_DATA``, else ``<repo>/../shared/data/real``).

    They are non-commercial test material: read from there, never copied into the repository.
    """
    env = os.environ.get("MONO3D_REAL_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"

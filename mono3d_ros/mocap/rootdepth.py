"""Root depth from the person's box area (thesis ch. 3, eq. 3.1): ``z = gamma_h gamma_p sqrt(fx fy A_real / A_img)``.

``A_img`` is the area (px^2) of the box of the person's confident 2-D keypoints, ``A_real`` the area (m^2) of the
box of the same keypoints of a reference body seen face-on, ``gamma_h = h / h_ref`` the height factor and
``gamma_p`` the pose factor.  The thesis learns both factors; here, when a body estimate exists (warm start, or the
neutral body at the initial orientation), its own face-on keypoint box gives ``A_real`` directly, which is the
product ``gamma_h^2 gamma_p^2 A_real(reference)``, so the factors default to 1.
"""
from __future__ import annotations

import numpy as np


def root_depth(area_img: float, fx: float, fy: float, area_real: float, gamma_h: float = 1.0,
               gamma_p: float = 1.0) -> float:
    """Depth (m) of the person root; areas in px^2 and m^2."""
    if area_img <= 0 or area_real <= 0:
        raise ValueError(f"areas must be positive, got A_img={area_img}, A_real={area_real}")
    return float(gamma_h * gamma_p * np.sqrt(fx * fy * area_real / area_img))


def box_area(points: np.ndarray) -> float:
    """Area of the axis-aligned box of points (N, >=2), using the first two coordinates."""
    points = np.asarray(points, dtype=np.float64)
    extent = points[:, :2].max(0) - points[:, :2].min(0)
    return float(extent[0] * extent[1])

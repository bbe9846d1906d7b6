"""The planar colour marker's plate (Appendix A, 3(a)): what the simulation renders and
the detectors look for.

A square plate with four disks k0..k3 of four distinct colours. Marker frame m: origin at
the centre of the plate's face, z_m the face normal (towards the camera), disk centres at
(+d, -d), (-d, -d), (+d, +d), (-d, +d) for k0..k3, so that Eq. 5's edge vectors
(p0 - p1), (p2 - p3) point along +x_m and (p2 - p0), (p3 - p1) along +y_m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MarkerGeometry:
    """plate_side: m, edge of the square plate. disk_radius: m. half_spacing d: m, disk
    centres at (+-d, +-d). colors: RGB 0..1 of k0..k3. hue_ranges: per disk, a tuple of
    (h_lo, h_hi) OpenCV hue ranges (0..179); sat_min, val_min: the OpenCV saturation and
    value floors (0..255) shared by the four colours."""

    plate_side: float = 0.036
    disk_radius: float = 0.0035
    half_spacing: float = 0.0115
    colors: tuple = ((0.85, 0.08, 0.08), (0.10, 0.75, 0.12), (0.10, 0.22, 0.90), (0.92, 0.85, 0.10))
    hue_ranges: tuple = (((0, 8), (170, 179)), ((45, 85),), ((100, 130),), ((20, 36),))
    sat_min: int = 120
    val_min: int = 50

    def model_points(self) -> np.ndarray:
        """Disk centres k0..k3 in the marker frame, (4, 3) m (Appendix A, 3(a)i)."""
        d = self.half_spacing
        return np.array([[d, -d, 0.0], [-d, -d, 0.0], [d, d, 0.0], [-d, d, 0.0]])


DEFAULT_MARKER = MarkerGeometry()

"""Pinhole model of the RGB-D cameras (Table 1): intrinsics and depth back-projection.

Camera frame C (OpenCV convention): x to the right in the image, y down, z along the
optical axis (depth), metres. Pixel (u, v): u column from the left, v row from the top;
integer coordinates are pixel centres. The principal point (cx, cy) is a property of the
sensor; for the simulated one (PyBullet TinyRenderer's pixel grid) it was measured as
(W/2, H/2 - 1) = (64, 63) at 128x128 (``tests/test_cameras_render.py`` checks it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """width, height: px. fov_deg: vertical (= horizontal, square pixels) field of view.
    depth_min, depth_max: m, the sensing range (depth outside it reads 0)."""

    width: int = 128
    height: int = 128
    fov_deg: float = 45.0
    depth_min: float = 0.05
    depth_max: float = 0.3

    @property
    def f(self) -> float:
        """Focal length, px."""
        return (self.height / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def cx(self) -> float:
        return self.width / 2.0

    @property
    def cy(self) -> float:
        return self.height / 2.0 - 1.0

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.f, 0.0, self.cx], [0.0, self.f, self.cy], [0.0, 0.0, 1.0]])

    def to_params(self, prefix: str = "camera_") -> dict[str, float]:
        return {f"{prefix}width": float(self.width), f"{prefix}height": float(self.height),
                f"{prefix}fov_deg": self.fov_deg, f"{prefix}depth_min_m": self.depth_min,
                f"{prefix}depth_max_m": self.depth_max}

    @classmethod
    def from_params(cls, params: dict, prefix: str = "camera_") -> "CameraIntrinsics":
        d = cls()
        return cls(int(params.get(f"{prefix}width", d.width)), int(params.get(f"{prefix}height", d.height)),
                   float(params.get(f"{prefix}fov_deg", d.fov_deg)),
                   float(params.get(f"{prefix}depth_min_m", d.depth_min)),
                   float(params.get(f"{prefix}depth_max_m", d.depth_max)))

    def project(self, p: np.ndarray) -> np.ndarray:
        """Pixel coordinates (..., 2) of camera-frame points (..., 3)."""
        p = np.asarray(p, float)
        return np.stack([self.f * p[..., 0] / p[..., 2] + self.cx, self.f * p[..., 1] / p[..., 2] + self.cy], -1)

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Viewing rays (..., 3) with z = 1 through pixel coordinates (..., 2)."""
        uv = np.asarray(uv, float)
        return np.stack([(uv[..., 0] - self.cx) / self.f, (uv[..., 1] - self.cy) / self.f,
                         np.ones(uv.shape[:-1])], -1)

    def back_project(self, depth: np.ndarray) -> np.ndarray:
        """The point image D (H, W, 3) of a metric depth image (H, W): (X, Y, Z) of every
        pixel in the camera frame (Z = depth; 0 where the depth is 0)."""
        H, W = depth.shape
        u = np.arange(W, dtype=np.float32)
        v = np.arange(H, dtype=np.float32)
        Z = depth.astype(np.float32)
        X = (u[None, :] - self.cx) / self.f * Z
        Y = (v[:, None] - self.cy) / self.f * Z
        return np.stack([X, Y, Z], -1)

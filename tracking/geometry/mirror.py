"""The sagittal mirror of the robot frame R (x right, y forward, z up): the reflection
x -> -x, M = diag(-1, 1, 1), which turns a right-arm set-up into a left-arm one.

Points map to M p. A rigid pose (4, 4) T maps to M T M: the mirror image of a body
described in its own frame, still a right-handed frame (its x axis reversed with the
world's); relative poses map the same way (M A M)^-1 (M B M) = M A^-1 B M, so a chain of
transforms mirrors link by link. A kinematic joint mirrors with its origin M o and its
axis -M a (revolute: M R(a, q) M = R(-M a, q), the same joint value) or M a
(prismatic). A physical marker is not mirrored: its design is placed at the mirrored pose.
"""
from __future__ import annotations

import numpy as np

M = np.diag([-1.0, 1.0, 1.0])
M4 = np.diag([-1.0, 1.0, 1.0, 1.0])


def mirror_points(p: np.ndarray) -> np.ndarray:
    """M p of points (..., 3) m."""
    return np.asarray(p, float) * np.array([-1.0, 1.0, 1.0])


def mirror_rotations(R: np.ndarray) -> np.ndarray:
    """M R M of rotations (..., 3, 3)."""
    return M @ np.asarray(R, float) @ M


def mirror_poses(T: np.ndarray) -> np.ndarray:
    """M T M of rigid poses (..., 4, 4) (homogeneous M = diag(-1, 1, 1, 1))."""
    return M4 @ np.asarray(T, float) @ M4


def mirror_revolute_axis(axis) -> np.ndarray:
    """The axis of a mirrored revolute joint, -M a: the same joint value turns the mirror
    image of the original motion."""
    return -(M @ np.asarray(axis, float))


def mirror_angles_yxz(angles: np.ndarray) -> np.ndarray:
    """YXZ angles (..., 3) of M R M from those of R: M R_y(a) M = R_y(-a), M R_x(b) M =
    R_x(b), M R_z(c) M = R_z(-c), so (a, b, c) -> (-a, b, -c)."""
    return np.asarray(angles, float) * np.array([-1.0, 1.0, -1.0])

"""The cable robot's measurement geometry (the device's, not the patient's): where its two
ropes leave the frame, the deflection angles of a rope, the rope end points from lengths
and angles, and the elbow from the two cuffs (Eq. 13 of Passon et al. 2020). Used by the
simulated robot, the fault injector and the game's view; pure numpy.

Robot frame R (x right, y forward, z up), metres. Outlets, by default, relative to the
nominal shoulder for a right arm (x mirrored for a left one): the wrist-rope outlet 0.70 m
above the shoulder over the middle of the table workspace, the proximal-rope outlet
0.70 m above the shoulder, lateral and slightly forward, over the elbow's workspace.

Deflection angles (our convention for ``RobotSample.deflection``): per rope the two tilt
angles of the rope direction u (outlet to cuff) from the downward vertical,
alpha = atan2(u_x, -u_z) (sideways, about y) and beta = atan2(u_y, -u_z) (forwards, about
x); u is parallel to (tan alpha, tan beta, -1). Valid while the cuff is below its outlet.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

WRIST, PROXIMAL = 0, 1  # rope order in every (..., 2, ...) array
DEFAULT_OUTLET_WRIST_M = (0.05, 0.45, 0.70)  # relative to the nominal shoulder (right arm), m
DEFAULT_OUTLET_PROXIMAL_M = (0.20, 0.15, 0.70)


def normalize(v: np.ndarray) -> np.ndarray:
    """v / |v| along the last axis."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def elbow_from_cuffs(wrist: np.ndarray, proximal: np.ndarray, l_p: float) -> np.ndarray:
    """Elbow position (..., 3) from the wrist and proximal cuff positions (..., 3), m:
    the line from the wrist cuff through the proximal cuff, extended by l_p (m)."""
    return l_p * normalize(proximal - wrist) + proximal  # Eq. 13


def tilt_angles(u: np.ndarray) -> np.ndarray:
    """Deflection angles (..., 2) rad (alpha, beta) of rope directions u (..., 3) from the
    downward vertical: alpha = atan2(u_x, -u_z), beta = atan2(u_y, -u_z)."""
    return np.stack([np.arctan2(u[..., 0], -u[..., 2]), np.arctan2(u[..., 1], -u[..., 2])], -1)


def direction_from_tilt(angles: np.ndarray) -> np.ndarray:
    """Unit rope directions (..., 3) from deflection angles (..., 2) rad (inverse of tilt_angles)."""
    tx, ty = np.tan(angles[..., 0]), np.tan(angles[..., 1])
    return normalize(np.stack([tx, ty, -np.ones_like(tx)], -1))


def rope_measurements(outlets: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ideal rope lengths (N, 2) m and deflection angles (N, 2, 2) rad for rope end points
    ends (N, 2, 3) and outlets (2, 3), robot frame."""
    d = ends - outlets
    length = np.linalg.norm(d, axis=-1)
    return length, tilt_angles(d / length[..., None])


def ends_from_ropes(outlets: np.ndarray, lengths: np.ndarray, deflection: np.ndarray) -> np.ndarray:
    """Rope end points (N, 2, 3) m from lengths (N, 2) m and deflection angles (N, 2, 2) rad."""
    return outlets + lengths[..., None] * direction_from_tilt(deflection)


def outlet_positions(outlet_wrist: Sequence[float], outlet_proximal: Sequence[float], nominal_shoulder: np.ndarray,
                     arm_side: str) -> np.ndarray:
    """Outlet positions (2, 3) (wrist rope, proximal rope) in R, m, of outlets given (3,) m
    relative to the nominal shoulder for a right arm (x mirrored for a left one)."""
    mirror = np.array([-1.0 if arm_side == "left" else 1.0, 1.0, 1.0])
    rel = np.array([outlet_wrist, outlet_proximal], dtype=float) * mirror
    return np.asarray(nominal_shoulder, dtype=float) + rel

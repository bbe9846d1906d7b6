"""The marker-pose smoothing of the improved pipeline (tracking.optical.smoothing): analytic
motions, the filter against the true pose."""
import numpy as np
from scipy.spatial.transform import Rotation

from tracking.geometry.se3 import make_T
from tracking.optical.smoothing import PoseAlphaBeta

DT = 0.015  # s, the cameras' frame period
T_S = np.arange(400) * DT


def _errors_deg(f: PoseAlphaBeta, angle: np.ndarray, noise_rad: float, seed: int) -> np.ndarray:
    """Per frame, the filtered orientation's error (deg) for a marker turning by ``angle``
    (rad) about its z axis, measured with white rotation noise of ``noise_rad`` per axis."""
    rng = np.random.default_rng(seed)
    out = []
    for tk, a in zip(T_S, angle):
        R = Rotation.from_rotvec([0.0, 0.0, a]).as_matrix()
        measured = Rotation.from_rotvec(rng.normal(scale=noise_rad, size=3)).as_matrix() @ R
        T = f.update(float(tk), make_T(measured, np.zeros(3)))
        out.append(np.linalg.norm(Rotation.from_matrix(T[:3, :3] @ R.T).as_rotvec()))
    return np.degrees(np.array(out))


def test_adaptive_gains_follow_a_starting_movement_and_keep_the_smoothing_at_rest():
    acc = np.radians(200.0)  # rad/s^2 from rest at 1 s: 80 deg/s after 0.4 s, then steady
    ramp = np.clip(T_S - 1.0, 0.0, 0.4)
    angle = 0.5 * acc * ramp ** 2 + acc * 0.4 * np.clip(T_S - 1.4, 0.0, None)
    fixed = lambda: PoseAlphaBeta(alpha=0.15, beta=0.02)
    adaptive = lambda: PoseAlphaBeta(alpha=0.15, beta=0.02, alpha_fast=0.4)
    lag_fixed = _errors_deg(fixed(), angle, 0.0, 0)[T_S > 1.0].max()
    lag_adaptive = _errors_deg(adaptive(), angle, 0.0, 0)[T_S > 1.0].max()
    assert lag_adaptive < 0.4 * lag_fixed  # measured 0.66 against 2.15 deg
    # a still marker with 0.3 deg of noise per axis (0.52 deg per frame): smoothed as before
    still = np.zeros_like(T_S)
    rest = {name: float(np.sqrt(np.mean(_errors_deg(f(), still, np.radians(0.3), 1)[50:] ** 2)))
            for name, f in (("fixed", fixed), ("adaptive", adaptive))}
    assert rest["adaptive"] < 1.1 * rest["fixed"] and rest["adaptive"] < 0.5 * 0.52  # 0.21 / 0.21 deg


def test_fixed_gains_are_the_constant_velocity_filter():
    f = PoseAlphaBeta(alpha=0.3, beta=0.04)
    f.update(0.0, np.eye(4))
    assert f.gains() == (0.3, 0.04)
    g = PoseAlphaBeta(alpha=0.3, beta=0.04, alpha_fast=0.5, speed_ref=1.0)
    g.update(0.0, np.eye(4))
    g.w = np.array([0.0, 0.0, 2.0])  # beyond speed_ref: the fast gains, beta in proportion
    assert np.allclose(g.gains(), (0.5, 0.04 * 0.5 / 0.3))

"""Online estimation of the IMU's lever arm p_E (the elbow relative to the sensor, frame A).

Eq. 1 is linear in p_E: f_E = f_S + K p_E with K = [w]x^2 + [w_dot]x, and so is everything
after it (Eq. 2's rotation, the Butterworth low-pass, the detrend). Over a window the IMU's
joint acceleration in I is therefore

    a_I(t; p) = a_0(t) + G(t) p,   G(t) e_k = LP(R_IA(t) K(t) e_k)                 (Eq. 18)

(a_0: Eq. 1-2 with p = 0, gravity removed; LP: the window's low-pass). With the window's
heading delta(t) (the estimate and its drift rate), the robot's joint acceleration p_R should
equal Rz(delta) a_I, so p is the solution of a linear least squares problem,

    min_p sum_t |Rz(delta_t) (a_0 + G p) - p_R|^2 / sigma_r^2 + (p - p_0)^T L_0 (p - p_0)  (Eq. 19)

whose normal equations are accumulated over the windows (information form):

    H += w sum_t J_t^T J_t,  g += w sum_t J_t^T (p_R - Rz a_0),  J_t = Rz(delta_t) G(t)  (Eq. 20)
    p = (L_0 + H)^-1 (L_0 p_0 + g)                                                 (Eq. 21)

with w = (effective independent samples of the window / samples) / sigma_r^2. The prior p_0
is the configured placement (``TrackerConfig.sensor_to_elbow_m``, ``sensor_lateral_m``) with
the sds of ``TrackerConfig``; the anterior component is held at 0 by a tight prior (the
sensor sits on the lateral aspect).

Observability: the lever arm is seen through the angular acceleration and the centripetal
term; slow or purely translational movement leaves H small in the corresponding direction
and the prior dominates (``observable`` is False while the smallest eigenvalue of H is below
that of L_0). Windows only count once the heading has converged and the window was accepted
(its delta is trusted), and a window whose residual RMS exceeds ``max_residual`` is refused.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tracking.geometry.rotations import cross3, quat_rotate
from tracking.inertial.joint_acceleration import GRAVITY, detrend_columns


def joint_acceleration_basis(quat_IA: np.ndarray, acc: np.ndarray, gyr: np.ndarray,
                             gyr_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 18 before the low-pass: (a_0 (N, 3), G (N, 3, 3)) such that Eq. 1-2 with the lever
    arm p give a_0 + G @ p (m/s^2, frame I). quat_IA (N, 4) A to I; acc, gyr, gyr_dot (N, 3)
    in A."""
    a0 = quat_rotate(quat_IA, acc)
    a0[:, 2] -= GRAVITY
    G = np.empty((len(acc), 3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        e = np.broadcast_to(e, acc.shape)
        G[:, :, k] = quat_rotate(quat_IA, cross3(gyr, cross3(gyr, e)) + cross3(gyr_dot, e))
    return a0, G


@dataclass(frozen=True)
class LeverArmParams:
    """Parameters of the lever-arm estimation (Eq. 18-21).

    enabled: estimate p_E (reported in the diagnostics and session.json).
    apply: use the estimate in Eq. 1 of the heading windows (False: the configured p_E). Off
    by default: measured on S1..S5, the correct lever arm makes the heading worse, not better
    (docs/inertial.md, "Self-calibration").
    lateral: the applied configured p_E includes the configured lateral offset (False: p_E =
    [d, 0, 0], the paper's and today's default; same measurement). The estimate's prior always
    includes it.
    residual_sd: sigma_r of Eq. 19, m/s^2 (the low-passed joint accelerations' disagreement).
    window_s: the trailing part of each heading window used, s.
    every: use every this many-th accepted, converged heading window (the estimate changes
    slowly; the basis costs four times Eq. 1-2).
    samples_per_s: effective independent samples per second of the low-passed signals
    (twice the 0.5-Hz cutoff).
    max_residual: windows with a larger residual RMS (at the current p) are refused, m/s^2.
    anterior_sd_m: prior sd of the anterior component (held near 0), m.
    """

    enabled: bool = True
    apply: bool = False
    lateral: bool = False
    residual_sd: float = 0.03
    window_s: float = 8.0
    every: int = 2
    samples_per_s: float = 1.0
    max_residual: float = 0.15
    anterior_sd_m: float = 0.005


class LeverArmEstimator:
    """Recursive estimate of p_E (m, frame A) with the configured placement as prior.

    prior: (3,) m, the configured p_E (with its lateral offset); prior_sd: (3,) m its sds (the
    anterior one from params); configured: (3,) m, the p_E applied unless ``params.apply``.
    ``update(t, a0, G, p_R, delta)`` with one window's low-passed, detrended signals;
    ``p_E`` the current estimate, ``applied`` what Eq. 1 uses.
    """

    def __init__(self, prior: np.ndarray, prior_sd: np.ndarray, configured: np.ndarray,
                 params: LeverArmParams = LeverArmParams()):
        self.p = params
        self.prior = np.asarray(prior, dtype=float)
        self.configured = np.asarray(configured, dtype=float)
        sd = np.asarray(prior_sd, dtype=float).copy()
        sd[1] = params.anterior_sd_m
        if not np.all(sd > 0):
            raise ValueError(f"LeverArmEstimator: prior_sd: expected positive sds, got {prior_sd!r}")
        self.L0 = np.diag(1.0 / sd ** 2)
        self.H = np.zeros((3, 3))
        self.g = np.zeros(3)
        self.accepted = 0
        self.refused = 0
        self._eligible = 0
        self._p = self.prior.copy()

    def due(self, eligible: bool) -> bool:
        """Whether to update with the current heading window (``eligible``: accepted with a
        converged heading): every ``params.every``-th eligible window."""
        if not (self.p.enabled and eligible):
            return False
        self._eligible += 1
        return self._eligible % self.p.every == 0

    @property
    def p_E(self) -> np.ndarray:
        return self._p

    @property
    def applied(self) -> np.ndarray:
        """The lever arm Eq. 1 uses in the heading windows (m, frame A)."""
        return self._p if self.p.apply else self.configured

    @property
    def sd(self) -> np.ndarray:
        """Posterior sds of p_E (m)."""
        return np.sqrt(np.diag(np.linalg.inv(self.L0 + self.H)))

    @property
    def observable(self) -> bool:
        """Whether the movement so far has informed every free direction more than the prior."""
        ev = np.linalg.eigvalsh(self.H[np.ix_((0, 2), (0, 2))])
        return bool(ev[0] >= self.L0[0, 0] and ev[0] >= self.L0[2, 2])

    def update(self, t: np.ndarray, a0: np.ndarray, G: np.ndarray, p_R: np.ndarray, delta: np.ndarray) -> bool:
        """Eq. 20-21 with one window: t (N,) s; a0 (N, 3), G (N, 3, 3), p_R (N, 3) m/s^2 (low-passed,
        detrended); delta (N,) rad the heading at t. Returns whether the window was used."""
        if not self.p.enabled or len(t) < 8:
            return False
        c, s = np.cos(delta), np.sin(delta)
        Rz = np.zeros((len(t), 3, 3))
        Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
        J = Rz @ G  # (N, 3, 3)
        b = p_R - np.einsum("nij,nj->ni", Rz, a0)
        res = b - J @ self._p
        rms = float(np.sqrt(np.mean(np.sum(res * res, axis=1))))
        if not math.isfinite(rms) or rms > self.p.max_residual:
            self.refused += 1
            return False
        n_eff = max((t[-1] - t[0]) * self.p.samples_per_s, 1.0)
        w = n_eff / len(t) / self.p.residual_sd ** 2
        self.H += w * np.einsum("nki,nkj->ij", J, J)
        self.g += w * np.einsum("nki,nk->i", J, b)
        self._p = np.linalg.solve(self.L0 + self.H, self.L0 @ self.prior + self.g)
        self.accepted += 1
        return True

    def update_window(self, t_now: float, sig, estimate: float, t_ref: float, rate: float) -> bool:
        """``update`` with the last ``params.window_s`` of a window's basis ``sig`` (robot times,
        (N, 12) basis, robot joint acceleration, positions: ``tracking.inertial.window``, or
        None), detrended, at the heading estimate + rate (t - t_ref) (rad, rad/s)."""
        if sig is None:
            return False
        tr, basis, pdd, _ = sig
        sel = tr > t_now - self.p.window_s
        n = int(np.count_nonzero(sel))
        if n < 8:
            return False
        x = detrend_columns(np.concatenate([basis[sel], pdd[sel]], axis=1), "linear")
        return self.update(tr[sel], x[:, :3], x[:, 3:12].reshape(n, 3, 3), x[:, 12:], estimate + rate * (tr[sel] - t_ref))

    def summary(self) -> dict:
        """Estimate, uncertainty and observability (m), for diagnostics and session.json."""
        sd = self.sd
        return {"sensor_to_elbow_m": round(float(self._p[0]), 4), "sensor_to_elbow_sd_m": round(float(sd[0]), 4),
                "sensor_lateral_m": round(float(abs(self._p[2])), 4), "sensor_lateral_sd_m": round(float(sd[2]), 4),
                "lever_arm_m": [round(float(v), 4) for v in self._p], "observable": self.observable,
                "windows_accepted": self.accepted, "windows_refused": self.refused}

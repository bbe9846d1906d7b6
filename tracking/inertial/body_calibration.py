"""Online estimation of the upper-arm length l_A (GH centre to elbow) from the tracker's signals.

Derivation (docs/inertial.md, "Self-calibration", Eq. 14-17). With the heading known, Eq. 12
gives the shoulder s(t) = e(t) - l_A x_A(t) (e: the robot's elbow, x_A: the humerus axis in
R, unit). At calibration the set-up measures the nominal shoulder n, where the shoulder sits
while the patient moves properly. A sample's least-squares length given s = n is

    l(t) = (e(t) - n) . x_A(t)                                               (Eq. 14)

(the length that puts the shoulder nearest n). Per window (one heading step) the median of
Eq. 14 is one measurement m_k with standard deviation ``window_sd_m`` (the scatter the
shoulder's own motion during proper movement leaves: scapular rhythm, 1.5-3.5 cm from n).
With the configured (tape-measured) l_0 as the prior of standard deviation sigma_0, the
posterior after K accepted windows is

    I_K = 1 / sigma_0^2 + K / sigma_w^2                                     (Eq. 15)
    l_K = (l_0 / sigma_0^2 + sum_k m_k / sigma_w^2) / I_K,  sd_K = I_K^(-1/2)  (Eq. 16)

Observability: a window informs l_A only while the shoulder is where it was calibrated, i.e.
while the patient does not compensate. A window is refused when the median distance of its
shoulder estimates (with the current l_K) from n exceeds ``max_displacement_m``
(``COMPENSATING``, Eq. 17) -- a trunk lean along the arm would otherwise enter l_A one for
one -- and while the heading has not converged (x_A unknown: ``NO_HEADING``) or the window
has fewer than ``min_samples`` states (``SHORT``). Refused windows keep the estimate; with no
accepted window at all the prior is kept and ``converged`` stays False.

Why not the variance of s over a window (s still while the arm rotates): in proper movement
the shoulder moves with the arm (scapulohumeral rhythm), so minimising the variance absorbs
that motion into l_A (measured +2.5 cm on S2), while Eq. 14 is anchored at n.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from tracking.inertial.lever_arm import LeverArmEstimator
from tracking.state import BodyCalibration


class BodyVerdict(StrEnum):
    """What the estimator did with one window (``BodyCalibrationState.verdict``)."""

    ACCEPTED = "accepted"
    NO_HEADING = "no_heading"  # no converged heading yet: x_A unknown
    SHORT = "short"  # too few states in the window
    COMPENSATING = "compensating"  # the shoulder is away from the nominal one: l_A not observable


@dataclass(frozen=True)
class BodyCalibrationParams:
    """Parameters of the upper-arm length estimation (Eq. 14-17).

    enabled: estimate l_A (False: the configured length throughout).
    window_sd_m: sd of one window's median of Eq. 14 during proper movement, m.
    max_displacement_m: Eq. 17, windows whose median shoulder displacement from the nominal
    one exceeds this are refused, m.
    min_samples: least states in a window.
    converged_sd_m: the estimate counts as converged once its sd is below this, m.
    """

    enabled: bool = True
    window_sd_m: float = 0.015
    max_displacement_m: float = 0.06
    min_samples: int = 25
    converged_sd_m: float = 0.005


@dataclass
class BodyCalibrationState:
    """The posterior of Eq. 15-16 and the current window.

    info: I_K, 1/m^2; weighted: l_0 / sigma_0^2 + sum m_k / sigma_w^2, 1/m. accepted,
    refused: window counts. verdict: the last window's ``BodyVerdict``. window_length,
    window_displacement: the current window's Eq. 14 values and shoulder displacements, m.
    """

    info: float
    weighted: float
    accepted: int = 0
    refused: int = 0
    verdict: BodyVerdict | None = None
    window_length: list = field(default_factory=list)
    window_displacement: list = field(default_factory=list)


class UpperArmLengthEstimator:
    """Recursive estimate of l_A (m) with the configured length as prior.

    prior_m, prior_sd_m: the configured length and its uncertainty (``TrackerConfig``).
    nominal_shoulder: (3,) m in R, the calibrated shoulder n; None: nothing is estimated.
    Feed ``add(elbow, x_A)`` per published state with a converged heading and
    ``close_window()`` once per heading step.
    """

    def __init__(self, prior_m: float, prior_sd_m: float, nominal_shoulder: np.ndarray | None,
                 params: BodyCalibrationParams = BodyCalibrationParams()):
        if not (prior_sd_m > 0 and math.isfinite(prior_sd_m)):
            raise ValueError(f"UpperArmLengthEstimator: prior_sd_m: expected a positive number, got {prior_sd_m!r}")
        self.p = params
        self.prior_m = float(prior_m)
        self.prior_sd_m = float(prior_sd_m)
        self.nominal = None if nominal_shoulder is None else np.asarray(nominal_shoulder, dtype=float)
        self._nominal = None if self.nominal is None else self.nominal.tolist()
        w0 = 1.0 / self.prior_sd_m ** 2
        self.st = BodyCalibrationState(info=w0, weighted=self.prior_m * w0)

    @property
    def active(self) -> bool:
        return self.p.enabled and self.nominal is not None

    @property
    def length_m(self) -> float:
        """The current estimate l_K (Eq. 16), m."""
        return self.st.weighted / self.st.info

    @property
    def sd_m(self) -> float:
        """Its standard deviation, m."""
        return self.st.info ** -0.5

    @property
    def converged(self) -> bool:
        return self.st.accepted > 0 and self.sd_m <= self.p.converged_sd_m

    def add(self, elbow, x_A) -> None:
        """One state: elbow (3,) m (an array or 3 floats) and the unit humerus axis x_A (3
        floats) in R. (Floats: this runs per robot sample.)"""
        if not self.active:
            return
        (ex, ey, ez), (nx, ny, nz) = elbow.tolist() if isinstance(elbow, np.ndarray) else elbow, self._nominal
        d0, d1, d2 = ex - nx, ey - ny, ez - nz
        x, y, z = x_A
        proj = d0 * x + d1 * y + d2 * z  # Eq. 14
        l_k = self.length_m
        sx, sy, sz = d0 - l_k * x, d1 - l_k * y, d2 - l_k * z  # shoulder - n
        self.st.window_length.append(proj)
        self.st.window_displacement.append(math.sqrt(sx * sx + sy * sy + sz * sz))

    def close_window(self, heading_converged: bool) -> BodyVerdict | None:
        """End the current window: accept its median of Eq. 14 (Eq. 15-16) or refuse it."""
        if not self.active:
            return None
        st = self.st
        n = len(st.window_length)
        if not heading_converged and n == 0:
            verdict = BodyVerdict.NO_HEADING
        elif n < self.p.min_samples:
            verdict = BodyVerdict.SHORT
        elif float(np.median(st.window_displacement)) > self.p.max_displacement_m:  # Eq. 17
            verdict = BodyVerdict.COMPENSATING
        else:
            verdict = BodyVerdict.ACCEPTED
            w = 1.0 / self.p.window_sd_m ** 2
            st.info += w  # Eq. 15
            st.weighted += w * float(np.median(st.window_length))  # Eq. 16
        if verdict == BodyVerdict.ACCEPTED:
            st.accepted += 1
        else:
            st.refused += 1
        st.verdict = verdict
        st.window_length.clear()
        st.window_displacement.clear()
        return verdict

    def summary(self) -> dict:
        """Estimate, uncertainty and convergence (m), for diagnostics and session.json."""
        return {"upper_arm_length_m": round(self.length_m, 4), "upper_arm_length_sd_m": round(self.sd_m, 4),
                "upper_arm_length_prior_m": round(self.prior_m, 4), "converged": self.converged,
                "windows_accepted": self.st.accepted, "windows_refused": self.st.refused,
                "observable": self.active}


def published_calibration(body: UpperArmLengthEstimator, lever: LeverArmEstimator) -> BodyCalibration | None:
    """What a tracker publishes of its l_A and IMU-position estimates (None: neither estimated)."""
    if not (body.active or lever.p.enabled):
        return None
    sd = lever.sd
    return BodyCalibration(body.length_m, body.sd_m, body.converged, float(lever.p_E[0]), float(sd[0]),
                           float(abs(lever.p_E[2])), float(sd[2]), lever.observable)

"""The arm at rest or barely excited: detection, the heading held through it, its uncertainty.

While the patient rests, the heading-offset estimator sees no motion and takes no window, so
the offset applied is a prediction. Two things move the 6-D frame's heading meanwhile:

- the drift the estimator's line already models (the residual gyroscope bias of the motion
  before the rest), and
- VQF's bias estimate changing: at rest VQF re-estimates the bias (rest-bias estimation, and
  motion-bias estimation between its rest detections), and the frame's heading drifts at the
  vertical component of the bias error, z_I . (b_hat - b_true). A change of b_hat since the
  drift line was fitted (time t_a) therefore changes the drift rate by
  z_I . (b_hat(t) - b_hat(t_a)), which the tracker integrates (``BiasDrift``) and adds to the
  line; from then on the line is fitted to the estimates less this drift. The prediction
  goes no further than the line and the bias estimate justify.

``RestParams`` sets what counts as rest, how the uncertainty grows and when the heading is
no longer trusted (docs/inertial.md, "Rest and low excitation").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RestParams:
    """What counts as rest, and the heading's uncertainty while no window is accepted.

    gyr_dps: deg/s, RMS angular rate of the upper-arm IMU over ``window_s`` below which the
    arm is still (the gyroscope's bias, < 1 deg/s, included); elbow_speed: m/s, the mean
    elbow position of the window's second half lies less than this x half the window from
    that of its first half (means: the rope's oscillation averages out). Both hold: flag
    ``at_rest``; a rest ends when either exceeds ``release`` x its threshold (a breath or
    a twitch does not end it).
    sigma0_deg: deg, the heading's uncertainty right after an accepted window;
    sigma_rate_dps: deg/s, its growth while no window is accepted and the offset is
    predicted (the drift rate's uncertainty) or held without VQF detecting rest;
    sigma_hold_dps: deg/s, its growth while it is held and VQF detects rest (its rest-bias
    estimate stops the drift, up to its error);
    trust_deg: deg, beyond this the heading is not trusted (flag ``heading_uncertain``:
    shown, never judged).
    follow_bias: hold the offset while the arm rests and VQF detects rest, restart the
    drift line after it (at zero rate after ``bias_settle_s`` s held), integrate the change
    of VQF's bias estimate into the prediction from the first rest on (``BiasDrift``) and
    extrapolate the line through stillness beyond the heading's ``max_extrapolation_s``;
    False: the line alone (the published method).
    """

    gyr_dps: float = 5.0
    elbow_speed: float = 0.02
    window_s: float = 2.0
    release: float = 2.0
    sigma0_deg: float = 1.0
    sigma_rate_dps: float = 0.02
    sigma_hold_dps: float = 0.005
    trust_deg: float = 5.0
    bias_settle_s: float = 3.0
    follow_bias: bool = True

    def __post_init__(self) -> None:
        for name in ("gyr_dps", "elbow_speed", "window_s", "release", "sigma0_deg", "sigma_rate_dps", "sigma_hold_dps",
                     "trust_deg", "bias_settle_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"RestParams.{name}: expected a non-negative number, got {v!r}")


def arm_at_rest(gyr: np.ndarray, elbow: np.ndarray, params: RestParams, resting: bool = False) -> bool:
    """True when the arm is still over the window: gyr (N, 3) rad/s, the IMU samples of the
    last ``window_s``; elbow (M, 3) m, the robot's elbow over the same window. resting: it
    was at rest until now (the thresholds are ``release`` x higher)."""
    if len(gyr) < 2 or len(elbow) < 2:
        return False
    k = params.release if resting else 1.0
    rms = math.sqrt(float(np.mean(np.sum(gyr * gyr, axis=1))))
    if rms >= k * math.radians(params.gyr_dps):
        return False
    h = len(elbow) // 2
    moved = float(np.linalg.norm(elbow[h:].mean(axis=0) - elbow[:h].mean(axis=0)))
    return moved < k * params.elbow_speed * 0.5 * params.window_s


def heading_sigma(params: RestParams, unheld_s: float, held_s: float) -> float:
    """The heading's uncertainty (rad) since the last accepted window: sigma0, plus
    sigma_rate x the time the offset was predicted (``unheld_s``), plus sigma_hold x the
    time it was held at rest (``held_s``); linear, as a rate error integrates linearly."""
    return math.radians(params.sigma0_deg + params.sigma_rate_dps * max(unheld_s, 0.0)
                        + params.sigma_hold_dps * max(held_s, 0.0))


def vertical_in_sensor(quat_IS: np.ndarray) -> np.ndarray:
    """The vertical axis of frame I in sensor coordinates: the third row of R(q_IS);
    quat_IS (..., 4) [w, x, y, z] -> (..., 3)."""
    w, x, y, z = np.moveaxis(np.asarray(quat_IS, dtype=float), -1, 0)
    return np.stack([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)], axis=-1)


class BiasDrift:
    """The heading drift caused by the change of VQF's bias estimate since a reference time:
    C(t) = integral_{t_a}^{t} z_I . (b_hat - b_hat(t_a)) dt (rad), the offset to add to the
    drift line's prediction. Inactive (C = 0) until ``start``."""

    def __init__(self) -> None:
        self.value = 0.0
        self.bias_ref: np.ndarray | None = None

    @property
    def active(self) -> bool:
        return self.bias_ref is not None

    def start(self, t: np.ndarray, quat_IS: np.ndarray, bias_ref: np.ndarray, bias_now: np.ndarray) -> np.ndarray:
        """Start at the time of the drift line's fit, t[0], with the bias estimate then
        (``bias_ref``), having reached ``bias_now`` at t[-1] (the estimate in between taken
        as linear in time). t (N,) s and quat_IS (N, 4) of the IMU samples since the fit.
        Returns C at those samples (N,), rad."""
        self.bias_ref = np.array(bias_ref, dtype=float)
        t = np.asarray(t, dtype=float)
        if len(t) < 2:
            return np.zeros(len(t))
        frac = (t - t[0]) / max(t[-1] - t[0], 1e-9)
        rate = frac * (vertical_in_sensor(quat_IS) @ (np.asarray(bias_now, dtype=float) - self.bias_ref))
        c = np.concatenate([[0.0], np.cumsum(rate[1:] * np.diff(t))])
        self.value = float(c[-1])
        return c

    def update(self, dt: float, quat_IS: np.ndarray, bias: np.ndarray) -> float:
        """Integrate over one IMU period dt (s) with the current quaternion and bias (rad/s)."""
        w, x, y, z = quat_IS.tolist()
        db = (bias - self.bias_ref).tolist()
        self.value += dt * (2.0 * (x * z - w * y) * db[0] + 2.0 * (y * z + w * x) * db[1]
                            + (1.0 - 2.0 * (x * x + y * y)) * db[2])
        return self.value

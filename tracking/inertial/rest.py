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
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from tracking.geometry.rotations import wrap_angle
from tracking.inertial.hinge import HingeParams, HingeReference, hinge_axis_in_I, hinge_heading


@dataclass(frozen=True)
class RestParams:
    """What counts as rest, and the heading's uncertainty while no window is accepted.

    gyr_dps: deg/s, RMS angular rate of the upper-arm IMU over ``window_s`` below which the
    arm is still (the gyroscope's bias, < 1 deg/s, included); elbow_speed: m/s, the mean
    elbow position of the window's second half lies less than this x half the window from
    that of its first half (means: the rope's oscillation averages out). Both hold: flag
    ``at_rest``; a rest ends when either exceeds ``release`` x its threshold (a breath or
    a twitch does not end it).
    sigma0_deg: deg, the heading's uncertainty right after an accepted window: the windows'
    error in motion, calibrated against the simulation's truth (68 % of the states in motion
    within it, docs/inertial.md); sigma_early_deg instead for the first ``early_s`` s after
    the heading converged (the drift rate still from the short converging windows: the
    error is 3-4 deg then);
    sigma_rate_dps: deg/s, its growth while no window is accepted and the offset is
    predicted (the drift rate's uncertainty) or held without VQF detecting rest;
    sigma_hold_dps: deg/s, the least growth while it is held at rest; it grows at VQF's
    own bias uncertainty when that is larger (``OrientationFilter.bias_sigma``: the frame
    drifts at the vertical part of the bias error, and VQF's rest-bias estimate is the
    offset's only excitation then);
    trust_deg: deg, beyond this the heading is not trusted (flag ``heading_uncertain``:
    shown, never judged).
    follow_bias: hold the offset while the arm rests and VQF detects rest, restart the
    drift line after it (at zero rate after ``bias_settle_s`` s held), integrate the change
    of VQF's bias estimate into the prediction from the first rest on (``BiasDrift``) and
    extrapolate the line through stillness beyond the heading's ``max_extrapolation_s``;
    False: the line alone (the published method).
    hinge: the heading reference from the robot at rest (``tracking.inertial.hinge``):
    once learned, the offset at rest follows the elbow hinge instead of being held (with
    ``follow_bias`` only); None: never.
    """

    gyr_dps: float = 5.0
    elbow_speed: float = 0.02
    window_s: float = 2.0
    release: float = 2.0
    sigma0_deg: float = 1.5
    sigma_early_deg: float = 4.0
    early_s: float = 20.0
    sigma_rate_dps: float = 0.02
    sigma_hold_dps: float = 0.005
    trust_deg: float = 5.0
    bias_settle_s: float = 3.0
    follow_bias: bool = True
    hinge: HingeParams | None = HingeParams()

    def __post_init__(self) -> None:
        for name in ("gyr_dps", "elbow_speed", "window_s", "release", "sigma0_deg", "sigma_early_deg", "early_s",
                     "sigma_rate_dps", "sigma_hold_dps", "trust_deg", "bias_settle_s"):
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
    # sums / counts: np.mean's arithmetic without its wrapper (this runs every 0.2 s)
    rms = math.sqrt(float(np.add.reduce(np.add.reduce(gyr * gyr, axis=1))) / len(gyr))
    if rms >= k * math.radians(params.gyr_dps):
        return False
    h = len(elbow) // 2
    (x1, y1, z1), (x0, y0, z0) = (np.add.reduce(elbow[h:]) / (len(elbow) - h)).tolist(), (np.add.reduce(elbow[:h]) / h).tolist()
    moved = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2)
    return moved < k * params.elbow_speed * 0.5 * params.window_s


def heading_sigma(params: RestParams, unheld_s: float, held_deg: float, fix_deg: float | None = None) -> float:
    """The heading's uncertainty (rad) since the last fix: ``fix_deg`` (deg; None: sigma0,
    an accepted window), plus sigma_rate x the time the offset was predicted
    (``unheld_s``), plus what it grew while held at rest (``held_deg``, deg:
    ``held_growth``); linear, as a rate error integrates linearly."""
    fix = params.sigma0_deg if fix_deg is None else fix_deg
    return math.radians(fix + params.sigma_rate_dps * max(unheld_s, 0.0) + max(held_deg, 0.0))


def held_growth(params: RestParams, dt: float, bias_sigma: float) -> float:
    """What the held offset's uncertainty grows (deg) in dt s with VQF's bias uncertainty
    ``bias_sigma`` (rad/s): at that rate, at least at sigma_hold_dps."""
    return dt * max(params.sigma_hold_dps, math.degrees(bias_sigma))


def vertical_in_sensor(quat_IS: np.ndarray) -> np.ndarray:
    """The vertical axis of frame I in sensor coordinates: the third row of R(q_IS);
    quat_IS (..., 4) [w, x, y, z] -> (..., 3)."""
    w, x, y, z = np.moveaxis(np.asarray(quat_IS, dtype=float), -1, 0)
    return np.stack([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)], axis=-1)


def derotate(a: np.ndarray, drift: np.ndarray) -> np.ndarray:
    """Vectors a (N, 3) of frame I rotated by Rz(C) with C = ``drift`` (N,) rad: into the
    frame whose heading the bias drift does not move (a itself while C is all zero)."""
    if not drift.any():
        return a
    c, s = np.cos(drift), np.sin(drift)
    return np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1], a[:, 2]])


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


RECHECK_S = 0.2  # s between two rest tests (each over the last ``window_s``)


@dataclass
class RestState:
    """What the tracker keeps about rest (forgotten on a restart). drift: ``BiasDrift``;
    fit_bias: (time s, VQF's bias estimate rad/s) at the last accepted window before the
    drift started; hold_delta: the offset held (rad) from VQF's first rest detection in a
    rest to its end, else None; hold_s: s of VQF's rest detection in the hold;
    held_since_fit: s held since the last accepted window, held_deg: what the uncertainty
    grew (deg, ``held_growth``) meanwhile (while the hinge reference holds it, its own
    uncertainty instead: ``hinge``, ``fix_deg``); still: the last heading
    update found no motion; resting: the arm was at rest at the last state; rest_total: s
    at rest or still so far, rest_at_fit: its value at the last accepted window, and
    t_accepted: that window's time."""

    drift: BiasDrift = field(default_factory=BiasDrift)
    fit_bias: tuple[float, np.ndarray] | None = None
    hold_delta: float | None = None
    hold_s: float = 0.0
    held_since_fit: float = 0.0
    held_deg: float = 0.0
    still: bool = False
    resting: bool = False
    rest_total: float = 0.0
    rest_at_fit: float = 0.0
    t_accepted: float | None = None
    t_checked: float = -math.inf  # s, the last rest test
    hinge: HingeReference | None = None  # the robot's heading reference (``RestParams.hinge``)
    fix_deg: float | None = None  # deg, the uncertainty at the last fix (None: an accepted window's)
    t_converged: float | None = None  # s, the heading's convergence (None: not converged)
    disagreement: float | None = None  # rad, the hinge's offset less the one applied, in motion (Eq. H7)
    recent: deque = field(default_factory=deque)  # (t s, forearm (3,) R, z_I (3,)), the last window_s + RECHECK_S
    predicted: float = 0.0  # rad, the line plus C at the hinge filter's last step
    # (t s, dt s, forearm, z_I, C rad): states in motion, for k once a window covers them
    pending: deque = field(default_factory=deque)

    def offset(self, line: float | None) -> float | None:
        """The offset to apply (rad): held, else the line's plus the bias drift C."""
        if self.hold_delta is not None or line is None or not self.drift.active:
            return self.hold_delta if self.hold_delta is not None else line
        return float(wrap_angle(line + self.drift.value))

    def predicted_offset(self, line: float) -> float:
        """The IMU's own prediction of the offset (rad), held or not: the line's plus C."""
        return float(wrap_angle(line + self.drift.value)) if self.drift.active else line

    def flags(self, sigma: float | None, params: RestParams) -> list[str]:
        """The state's rest flags, given the offset's uncertainty ``sigma`` (rad or None)."""
        out = ["at_rest"] if self.resting else ["low_excitation"] if self.still else []
        if sigma is not None and sigma > math.radians(params.trust_deg):
            out.append("heading_uncertain")
        return out

    def sigma(self, t: float, params: RestParams, checked: bool = False) -> float:
        """The offset's uncertainty now (rad): the hinge reference's while it holds the
        offset, else ``heading_sigma`` since the last fix; ``checked``: at least the part of
        the hinge's disagreement in motion that k's own uncertainty does not explain (Eq.
        H7). The check weights the rest filter's start only; it is not published nor flagged,
        since on compensatory reaching it flagged 7 s of two reaches heading_uncertain
        while the shoulder was 1.4 cm off (median), better than before the flag."""
        if self.hinge is not None and self.hinge.active:
            return self.hinge.sigma
        sigma = self.calibrated_sigma(t, params)
        if not checked or self.disagreement is None:
            return sigma
        unexplained = self.disagreement ** 2 - self.hinge.beta_sigma() ** 2
        return math.sqrt(unexplained) if unexplained > sigma * sigma else sigma

    def calibrated_sigma(self, t: float, params: RestParams) -> float:
        """The offset's uncertainty (rad) from the calibration alone: ``heading_sigma`` since
        the last fix (not raised by the hinge's disagreement: k learns with it)."""
        since = t - self.t_accepted if self.t_accepted is not None else 0.0
        return heading_sigma(params, since - self.held_since_fit, self.held_deg, self.fix_deg)

    def after_window(self, res, heading, bias: np.ndarray, params: RestParams) -> bool:
        """After a heading update (``res``: its WindowResult). Returns True when the bias
        drift was dropped (the heading lost its convergence, so the line has no drift rate
        for C to complement; C starts again with the next rest once converged): the
        caller zeroes the buffered C."""
        self.still = res.verdict == "no_motion" and heading.defined
        dropped = self.drift.active and not heading.converged
        if dropped:
            self.drift, self.fit_bias = BiasDrift(), None
        if not heading.converged:
            self.t_converged = self.disagreement = None
            self.pending.clear()
        elif self.t_converged is None:
            self.t_converged = res.t
        if res.verdict == "accepted" and heading.converged and self.hinge is not None and res.t_ref is not None:
            self.learn_window(res, heading, params)
        if res.verdict == "accepted":
            if params.follow_bias and not self.drift.active and heading.converged:
                self.fit_bias = (res.t, np.array(bias, dtype=float))
            self.t_accepted, self.held_since_fit, self.held_deg, self.rest_at_fit = res.t, 0.0, 0.0, self.rest_total
            settled = self.t_converged is not None and res.t - self.t_converged >= params.early_s
            self.fix_deg = None if settled else params.sigma_early_deg
            heading.extension_s = 0.0
        return dropped

    def observe(self, t: float, dt: float, imu, robot, orientation, heading, params: RestParams,
                forearm: np.ndarray | None = None, quat_IS: np.ndarray | None = None,
                quat_SA: np.ndarray | None = None) -> None:
        """One state at t, dt s after the last: is the arm at rest (``arm_at_rest`` over the
        last window of the tracker's ``imu`` and ``robot`` buffers; a slack sample's elbow is
        there, extrapolated)? While it rests or the heading sees no motion the time extends
        the drift line, the first such moment once converged starts the bias drift C
        (back-filled into the IMU buffer from the last fit on), and from VQF's first rest
        detection (``orientation.rest``) the offset is held until the rest ends; once the
        hinge reference has learned (``hinge_step``), from the rest's start it follows the
        robot's forearm instead. forearm: (3,) m, R, wrist cuff minus proximal cuff of this
        state's robot sample (None: no valid sample); quat_IS: the 6-D orientation now (None:
        the IMU is lost); quat_SA: the sensor alignment."""
        if not t - RECHECK_S < self.t_checked <= t:  # the test looks at 2 s: every 0.2 s will do
            self.t_checked = t
            _, i = imu.since(t - params.window_s)
            _, r = robot.since(t - params.window_s)
            self.resting = arm_at_rest(i["gyr"], r["elbow"], params, self.resting)
        rest = self.resting
        if self.hold_delta is not None and not rest:
            self.end_hold(t, heading, orientation.bias, params)
        if params.follow_bias and params.hinge is not None and heading.converged:
            z_I = None if forearm is None or quat_IS is None else hinge_axis_in_I(quat_IS, quat_SA)
            if z_I is not None:  # what the rest test looked at: the hinge reference rewinds to it
                self.recent.append((t, forearm, z_I))
            while self.recent and self.recent[0][0] < t - params.window_s - RECHECK_S:
                self.recent.popleft()
            self.hinge_step(t, dt, rest, forearm, z_I, orientation, heading, params)
        if not (rest or self.still):
            return
        bias, vqf_rest = orientation.bias, orientation.rest
        self.rest_total += dt
        if not params.follow_bias:
            return
        if not self.drift.active and self.fit_bias is not None:
            ti, rows = imu.since(self.fit_bias[0])
            rows["drift"][:] = self.drift.start(ti, rows["quat"], self.fit_bias[1], bias)
        heading.extension_s = self.rest_total - self.rest_at_fit
        if self.hinge is not None and self.hinge.active:
            if vqf_rest:
                self.hold_s += dt
        elif rest and self.hold_delta is None and vqf_rest and heading.converged:
            self.hold_delta, self.hold_s = self.offset(heading.offset(t)), 0.0  # VQF estimates the bias
        elif self.hold_delta is not None:
            if vqf_rest:
                self.hold_s += dt
            self.held_since_fit += dt
            self.held_deg += held_growth(params, dt, orientation.bias_sigma)

    def end_hold(self, t: float, heading, bias: np.ndarray, params: RestParams) -> None:
        """The rest ends: the drift line restarts at the held offset. After ``bias_settle_s``
        of VQF's rest detection in it, VQF's rest-bias estimate has replaced the bias error
        the line's rate modelled, so the rate restarts at zero and C from the bias now."""
        settled = self.hold_s >= params.bias_settle_s
        heading.restart_line(t, float(wrap_angle(self.hold_delta - self.drift.value)), 0.0 if settled else None)
        if settled and self.drift.active:
            self.drift.bias_ref = np.array(bias, dtype=float)
        self.hold_delta = self.disagreement = None  # (the line restarts where the hinge put it)
        self.pending.clear()  # the line restarts: the windows to come do not cover the states before
        if self.hinge is not None and self.hinge.active:  # the hinge's estimate is the fix the line restarts from
            self.t_accepted, self.held_since_fit, self.held_deg = t, 0.0, 0.0
            self.fix_deg = math.degrees(self.hinge.sigma)
            self.hinge.stop()

    def learn_window(self, res, heading, params: RestParams) -> None:
        """An accepted window (``res``, converged) with its reference time t_ref: k learns from
        the states in motion up to t_ref (at most ``learn_span_s`` before it) at the drift
        line just fitted through the windows, plus C (Eq. H5): the line interpolated between
        its estimates, not extrapolated to the state's time as the offset applied then was
        (by 12-15 s, the window's centre and the low-pass's delay: where the drift rate still
        changes, as VQF's bias estimate settles, that is 2-3 deg off while the windows are
        within 1 deg). Each weighted by the windows' error at their reference time
        (``HingeParams.window_sigma_deg``: as small early after convergence as later)."""
        hp = params.hinge
        sigma = math.radians(hp.window_sigma_deg)
        learn = sigma <= math.radians(hp.learn_sigma_deg)
        while self.pending and self.pending[0][0] <= res.t_ref:
            ts, dts, forearm, z_I, c = self.pending.popleft()
            if learn and ts >= res.t_ref - hp.learn_span_s:
                self.hinge.learn(dts, forearm, z_I, float(wrap_angle(heading.offset(ts) + c)), sigma)

    def hinge_step(self, t: float, dt: float, rest: bool, forearm, z_I, orientation, heading,
                   params: RestParams) -> None:
        """The hinge reference (``tracking.inertial.hinge``), the heading converged: in
        motion with a trusted offset it learns k; from the rest's start (once learned) it
        holds the offset at its filtered estimate, measured on each valid robot sample.
        forearm: (3,) R, and z_I: the hinge axis in I (``hinge_axis_in_I``), or None;
        orientation: the 6-D filter (its bias uncertainty drives the filter's random walk)."""
        if self.hinge is None:
            self.hinge = HingeReference(params.hinge)
        ref = self.hinge
        if not rest:
            applied = self.offset(heading.offset(t))
            if z_I is not None and not self.still:  # k learns from it once a window covers it
                self.pending.append((t, dt, forearm, z_I, self.drift.value if self.drift.active else 0.0))
            while self.pending and self.pending[0][0] < t - params.hinge.learn_span_s - params.hinge.learn_lag_s:
                self.pending.popleft()
            if z_I is not None and ref.ready:  # Eq. H7: does the hinge agree with the offset applied?
                z, g = hinge_heading(forearm, z_I, ref.k, applied)
                if g >= params.hinge.min_slope and math.isfinite(z):
                    d = float(wrap_angle(z - applied))
                    prev = d if self.disagreement is None else self.disagreement
                    self.disagreement = prev + min(dt / params.hinge.check_tau_s, 1.0) * (d - prev)
            return
        if not ref.active:
            if not (ref.ready and z_I is not None):
                return
            prior = self.offset(heading.offset(t))
            self.predicted = self.predicted_offset(heading.offset(t))
            rate_sigma = math.radians(params.sigma_rate_dps) if params.hinge.follow_drift else 0.0
            ref.start(prior, self.sigma(t, params, checked=True), rate_sigma)
            self.hold_delta, self.hold_s = prior, 0.0
            # the rest began a window (the rest test's) ago: its samples, this one included,
            # measure the offset already (the arm was still then too)
            t_prev = self.recent[0][0] if self.recent else t
            for ts, fa, zi in self.recent:
                ref.update(ts - t_prev, fa, zi, orientation.bias_sigma)
                t_prev = ts
        else:
            pred = self.predicted_offset(heading.offset(t))
            drift = float(wrap_angle(pred - self.predicted)) if params.hinge.follow_drift else 0.0
            self.predicted = pred
            ref.update(dt, forearm if z_I is not None else None, z_I, orientation.bias_sigma, drift)
        self.hold_delta = ref.delta

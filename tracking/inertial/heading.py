"""Heading offset between the IMU reference frame I and the robot frame R (section 3.2).

The offset delta rotates I onto R about the common vertical axis: v_R = Rz(delta) v_I.

Pieces:

- the disagreement and its cost over a window (Eq. 3-4). With ``a`` the IMU joint
  acceleration (frame I) and ``p`` the robot's joint acceleration (frame R), both low-passed,
  ``c(delta) = A - 2 (B cos delta + C sin delta)`` with ``A = sum |a|^2 + |p|^2 - 2 a_z p_z``,
  ``B = sum(a_x p_x + a_y p_y)`` and ``C = sum(a_x p_y - a_y p_x)``: three sums per window
  give the cost on any grid (vectorised), and its exact minimiser is ``atan2(C, B)``;
- the grid optimisation optdelta (Eq. 5) and the two-step / one-step updates (Eq. 6-8);
- the window logic of section 3.2.2 (``HeadingEstimator``): every ``step_s`` look at the last
  ``window_s``, split it in sub-windows, require considerable motion, two-step updates until
  converged, one-step updates afterwards, hold the estimate while there is no motion.

Two parameter sets: ``PUBLISHED`` (the paper exactly) and ``DEFAULT`` (the improved variant:
exact minimiser, drift-rate compensation, shorter first windows, excitation checks).
All angles inside are radians; the parameter fields ending in ``_deg`` are degrees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from tracking.geometry.rotations import wrap_angle
from tracking.inertial.joint_acceleration import detrend_columns, group_delay
from tracking.inertial.motion import moving_subwindows

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- cost (Eq. 3-5)

def cost_coefficients(a_I: np.ndarray, p_R: np.ndarray) -> tuple[float, float, float]:
    """The sums (A, B, C) of Eq. 4 such that c(delta) = A - 2 (B cos delta + C sin delta).

    a_I: (N, 3) IMU joint acceleration in frame I; p_R: (N, 3) robot joint acceleration
    in frame R (m/s^2). Derivation: |Rz(d) a - p|^2 = |a|^2 + |p|^2 - 2 p . Rz(d) a and
    p . Rz(d) a = a_z p_z + cos d (a_x p_x + a_y p_y) + sin d (a_x p_y - a_y p_x).
    """
    ax, ay = a_I[:, 0], a_I[:, 1]
    px, py = p_R[:, 0], p_R[:, 1]
    A = float(np.sum(a_I * a_I) + np.sum(p_R * p_R) - 2.0 * np.dot(a_I[:, 2], p_R[:, 2]))
    B = float(np.dot(ax, px) + np.dot(ay, py))
    C = float(np.dot(ax, py) - np.dot(ay, px))
    return A, B, C


def cost(delta, coeffs: tuple[float, float, float]) -> np.ndarray:
    """Eq. 4 evaluated on an array of offsets (rad) from the window's sums."""
    A, B, C = coeffs
    d = np.asarray(delta, dtype=float)
    return A - 2.0 * (B * np.cos(d) + C * np.sin(d))


def cost_direct(delta: float, a_I: np.ndarray, p_R: np.ndarray) -> float:
    """Eq. 3-4 literally, with quaternions (reference implementation for tests)."""
    from tracking.geometry.rotations import quat_from_yaw, quat_rotate

    d = quat_rotate(quat_from_yaw(delta), a_I) - p_R  # Eq. 3
    return float(np.sum(d * d))  # Eq. 4


def optdelta(grid: np.ndarray, coeffs: tuple[float, float, float]) -> float:
    """Eq. 5: the grid value (rad) with the smallest cost."""
    grid = np.asarray(grid, dtype=float)
    return float(grid[np.argmin(cost(grid, coeffs))])


def closed_form_delta(coeffs: tuple[float, float, float]) -> float:
    """The exact minimiser of Eq. 4, rad in [-pi, pi)."""
    _, B, C = coeffs
    return float(wrap_angle(math.atan2(C, B)))


def two_step(coeffs, coarse_step: float, fine_halfwidth: float, fine_step: float) -> float:
    """Eq. 6-7: coarse grid over the full circle, then a fine grid around its minimum (rad)."""
    coarse = np.arange(0.0, TWO_PI - 1e-12, coarse_step)  # Eq. 6
    d0 = optdelta(coarse, coeffs)
    return one_step(coeffs, d0, fine_halfwidth, fine_step)  # Eq. 7


def one_step(coeffs, centre: float, halfwidth: float, step: float) -> float:
    """Eq. 8: fine grid centred on the previous estimate (rad)."""
    n = int(round(halfwidth / step))
    fine = centre + step * np.arange(-n, n + 1)
    return optdelta(fine, coeffs)


# --------------------------------------------------------------------------- window logic

class Solver(StrEnum):
    """How a window's offset is found: the grid search of Eq. 6-8, or the exact minimiser
    of Eq. 4, atan2(C, B)."""

    GRID = "grid"
    CLOSED = "closed"


class Detrend(StrEnum):
    """What is removed from both joint accelerations over a window before the cost."""

    NONE = "none"
    MEAN = "mean"
    LINEAR = "linear"


class Verdict(StrEnum):
    """What a heading update did with its window (``WindowResult.verdict``)."""

    ACCEPTED = "accepted"  # an estimate was taken
    SHORT = "short"  # too little data yet
    NO_MOTION = "no_motion"  # too few sub-windows with considerable motion: the estimate holds
    LOW_EXCITATION = "low_excitation"  # the robot's horizontal acceleration is below min_horizontal_acc
    INCOHERENT = "incoherent"  # the two signals disagree in shape (below min_coherence)
    OUTLIER = "outlier"  # converged, and the estimate is too far from the prediction


def _choice(owner: str, name: str, enum: type[StrEnum], value) -> StrEnum:
    """``value`` as a member of ``enum``; ValueError naming ``owner.name`` otherwise."""
    try:
        return enum(value)
    except ValueError:
        raise ValueError(f"{owner}.{name}: expected one of {[m.value for m in enum]}, got {value!r}") from None


@dataclass(frozen=True)
class HeadingParams:
    """Parameters of the heading estimation (section 3.2.2); the field defaults are the
    paper's values (``PUBLISHED``)."""

    window_s: float = 20.0  # length of the considered window
    step_s: float = 5.0  # time between updates
    sub_window_s: float = 4.0  # five 4-s sub-windows in a 20-s window
    sphere_diameter_m: float = 0.10  # considerable motion: the elbow leaves this sphere
    moving_fraction: float = 0.6  # enough motion: >= 3 of 5 sub-windows move
    coarse_step_deg: float = 5.0  # Eq. 6
    fine_halfwidth_deg: float = 5.0  # Eq. 7-8
    fine_step_deg: float = 1.0  # Eq. 7-8
    gyr_cutoff_hz: float = 2.5  # low-pass before differentiating the angular rate (Eq. 1)
    acc_cutoff_hz: float = 0.5  # low-pass of both joint accelerations
    filter_order: int = 5
    zero_phase: bool = False  # 0.5-Hz low-pass: causal (same lag on both signals) or zero-phase
    settle_s: float = 5.0  # data kept before the window so the causal filters have settled
    converge_count: int = 5  # converged when this many successive estimates ...
    converge_tol_deg: float = 5.0  # ... each change by at most this much
    solver: Solver = Solver.GRID  # GRID: Eq. 6-8; CLOSED: exact minimiser atan2(C, B)
    first_window_s: float = 20.0  # the first update needs this much data
    converging_window_s: float | None = None  # until converged, windows at most this long (None:
    # window_s). Short windows forget the start, where the 6-D inclination is still ~1 deg off
    # (gyroscope bias not yet estimated) and leaks gravity into a_I
    drift: bool = False  # estimate the drift rate of the offset and extrapolate to now
    rate_history_s: float = 60.0  # estimates used for the drift rate
    rate_min_window_s: float = 20.0  # only estimates of windows this long feed the drift rate
    converging_rate: bool = False  # until converged, converging windows feed the drift rate too (>= 3, >= 2 steps)
    max_rate_deg_s: float = 1.0  # drift rates beyond this are clipped (MEMS gyroscopes after
    # the 6-D filter's bias estimation: 0.1-0.8 deg/s, paper section 4.3)
    max_extrapolation_s: float = 30.0  # extrapolate the drift at most this long
    detrend: Detrend = Detrend.NONE  # removed from both signals over the window
    # (the 6-D filter's slowly varying inclination error leaks gravity into a_I)
    min_horizontal_acc: float = 0.0  # m/s^2, RMS of the robot's horizontal joint acceleration
    min_coherence: float = 0.0  # 0..1, |(B, C)| / (|a_h| |p_h|): the signals must agree
    still_motion_acc: float = math.inf  # m/s^2: converged, a window whose elbow stays inside the
    # sphere (small movements on the spot) still counts as moving when the robot's horizontal
    # joint acceleration reaches this RMS (inf: never; the paper's rule)
    outlier_deg: float = math.inf  # converged: reject estimates this far from the prediction
    reconverge_after: int = 3  # consecutive rejected estimates that restart the convergence
    tau_acc: float = 3.0  # s, accelerometer time constant of the 6-D filter (VQF default 3 s);
    # longer values keep the motion's accelerations out of the inclination, whose errors
    # would otherwise leak gravity into a_I in step with the motion and bias delta
    bias_sigma_init_dps: float | None = None  # deg/s, VQF's initial bias uncertainty (None: VQF's
    # 0.5 deg/s); larger values let the motion bias estimation converge within seconds
    lag_compensation: bool = False  # refer each estimate to the window centre minus the
    # group delay of the causal 0.5-Hz low-pass (the drifting offset is seen delayed)

    def __post_init__(self) -> None:
        object.__setattr__(self, "solver", _choice("HeadingParams", "solver", Solver, self.solver))
        object.__setattr__(self, "detrend", _choice("HeadingParams", "detrend", Detrend, self.detrend))
        for name in ("window_s", "step_s", "sub_window_s", "sphere_diameter_m", "coarse_step_deg",
                     "fine_step_deg", "gyr_cutoff_hz", "acc_cutoff_hz", "first_window_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"HeadingParams.{name}: expected a positive number, got {v!r}")
        if self.first_window_s > self.window_s:
            raise ValueError("HeadingParams.first_window_s: must not exceed window_s")
        if self.converge_count < 1:
            raise ValueError("HeadingParams.converge_count: expected >= 1")

    def with_(self, **changes) -> "HeadingParams":
        return replace(self, **changes)


PUBLISHED = HeadingParams()
DEFAULT = HeadingParams(
    solver=Solver.CLOSED,  # exact minimiser of Eq. 4 instead of the 1-deg grid
    step_s=4.0,  # updates every 4 s
    first_window_s=8.0,  # first estimate after 8 s of data (two 4-s sub-windows, both moving)
    converge_count=3,  # converged after three successive estimates ...
    converge_tol_deg=3.0,  # ... agreeing within 3 deg (after drift compensation)
    drift=True,  # drift rate from the estimates, extrapolated to now
    rate_history_s=40.0,  # the drift rate changes as the 6-D filter's bias estimate settles
    rate_min_window_s=12.0,
    lag_compensation=True,
    detrend=Detrend.LINEAR,
    min_horizontal_acc=0.02,
    min_coherence=0.9,  # windows whose signals disagree in shape (start-up inclination error) are skipped
    still_motion_acc=0.05,  # small movements on the spot (elbow inside the sphere) still excite the heading
    converging_window_s=8.0,  # until converged: the last 8 s only, so the start-up is forgotten soon
    converging_rate=True,  # a gyroscope bias of 1 deg/s drifts 4 deg between two 4-s updates
    outlier_deg=10.0,
    bias_sigma_init_dps=2.0,
)


@dataclass
class WindowResult:
    """What one update did. t: update time, s; verdict: a ``Verdict``; estimate: rad (the
    window's value at t_ref) or None; offset: the offset applied from t on (rad) or None."""

    t: float
    verdict: Verdict
    estimate: float | None = None
    t_ref: float | None = None
    offset: float | None = None
    moving: int = 0
    n_sub: int = 0
    horizontal_acc: float = 0.0
    coherence: float = 0.0
    converged: bool = False


@dataclass
class _Fit:
    t0: float
    delta0: float
    rate: float = 0.0
    t_last: float = 0.0  # time of the newest estimate behind the fit


class HeadingEstimator:
    """The window logic of section 3.2.2, fed with processed signals at each update.

    ``update(t_now, t, a_I, p_R, pos)`` takes the low-passed joint accelerations (IMU, frame I
    and robot, frame R) and the robot's joint positions, all at the robot's times ``t``
    (covering at least the window), decides whether the window holds enough motion, and
    updates the estimate. ``offset(t)`` is the heading offset to apply at time t (rad, None
    while undefined): held constant (published) or extrapolated with the drift rate (default)
    for at most ``max_extrapolation_s`` past the last estimate, plus ``extension_s``, which the
    tracker sets to the time the arm has rested since (``tracking.inertial.rest``).
    """

    def __init__(self, params: HeadingParams = DEFAULT, fs_robot: float = 25.0):
        self.p = params
        self.fs_robot = float(fs_robot)
        self.reset()

    def reset(self) -> None:
        self.history: list[tuple[float, float, float]] = []  # (t_ref, unwrapped estimate, window length)
        self.converged = False
        self.run = 0  # trailing estimates that agree with each other
        self.rejected = 0
        self._fit: _Fit | None = None
        self.t_data_start: float | None = None
        self.rebasing = False
        self.extension_s = 0.0  # s the drift line may extrapolate beyond max_extrapolation_s (rest)

    def rebase(self) -> None:
        """The IMU frame was re-anchored after a gap (``tracking.inertial.reanchor``): the
        estimate is kept (and extrapolated with its drift rate), but it may have stepped by
        the re-anchoring error. The next window with enough motion is therefore not tested
        against the prediction (no outlier): its estimate replaces the history (the
        estimates before the gap belong to the old frame), the drift rate and the
        convergence are kept."""
        if self._fit is not None:
            self.rebasing = True

    def restart_line(self, t: float, delta: float, rate: float | None = None) -> None:
        """Restart the drift line at ``delta`` (rad) at time t, with ``rate`` (rad/s; None:
        the current one), after the tracker held the offset through a rest: the estimates
        before belong to the bias error before the rest, so they go; the convergence stays."""
        if self._fit is None:
            return
        pred = self._predict_unwrapped(t)
        self.history.clear()
        self._fit = _Fit(t, pred + float(wrap_angle(delta - pred)), self._fit.rate if rate is None else rate, t)
        self.extension_s = 0.0

    # ------------------------------------------------------------------ state
    @property
    def defined(self) -> bool:
        return self._fit is not None

    @property
    def convergence(self) -> float:
        """Progress towards convergence, 0..1."""
        if self.converged:
            return 1.0
        return min(self.run / self.p.converge_count, 1.0) * (0.99 if self.run else 0.0)

    @property
    def rate(self) -> float:
        return 0.0 if self._fit is None else self._fit.rate

    def offset(self, t: float) -> float | None:
        """Heading offset (rad, wrapped to [-pi, pi)) to apply at time t."""
        f = self._fit
        if f is None:
            return None
        if not self.p.drift:
            return float(wrap_angle(f.delta0))
        dt = min(t - f.t0, (f.t_last - f.t0) + self.p.max_extrapolation_s + self.extension_s)
        return float(wrap_angle(f.delta0 + f.rate * dt))

    def _predict_unwrapped(self, t: float) -> float | None:
        f = self._fit
        if f is None:
            return None
        if not self.p.drift:
            return f.delta0
        dt = min(t - f.t0, (f.t_last - f.t0) + self.p.max_extrapolation_s + self.extension_s)
        return f.delta0 + f.rate * dt

    # ------------------------------------------------------------------ update
    def update(self, t_now: float, t: np.ndarray, a_I: np.ndarray, p_R: np.ndarray,
               pos: np.ndarray) -> WindowResult:
        p = self.p
        if self.t_data_start is None:
            self.t_data_start = float(t[0]) if len(t) else t_now
        span = t_now - max(self.t_data_start, float(t[0]) if len(t) else t_now)
        full = p.window_s if (self.converged or p.converging_window_s is None) else p.converging_window_s
        length = min(full, span + 1e-9)
        if length + 1e-6 < p.first_window_s or len(t) < 4:
            return WindowResult(t_now, Verdict.SHORT, converged=self.converged)
        n_sub = max(int(math.floor(length / p.sub_window_s + 1e-6)), 1)
        moving = moving_subwindows(t, pos, t_now, n_sub, p.sub_window_s, p.sphere_diameter_m)
        n_moving = int(moving.sum())
        res = WindowResult(t_now, Verdict.NO_MOTION, moving=n_moving, n_sub=n_sub, converged=self.converged)
        still = False  # the elbow stayed inside the sphere: only enough acceleration makes it a window
        if n_moving < math.ceil(p.moving_fraction * n_sub - 1e-9):
            # before convergence, a short window may start where the motion started (after a
            # rest) when that is allowed (first_window_s < window_s): the trailing moving part
            run = 0
            while run < n_sub and moving[n_sub - 1 - run]:
                run += 1
            if self.converged and math.isfinite(p.still_motion_acc):
                still = True
            elif self.converged or p.first_window_s >= p.window_s or run * p.sub_window_s + 1e-6 < p.first_window_s:
                return res  # the estimate holds
            else:
                length = run * p.sub_window_s

        sel = t > t_now - length
        tw, a, r = t[sel], a_I[sel], p_R[sel]
        if p.detrend != Detrend.NONE:
            kind = "constant" if p.detrend == Detrend.MEAN else "linear"  # scipy's names
            a = detrend_columns(a, kind)
            r = detrend_columns(r, kind)
        # reference time: the excitation-weighted centre of the window
        w = np.linalg.norm(a[:, :2], axis=1) * np.linalg.norm(r[:, :2], axis=1)
        t_ref = float(np.dot(w, tw) / w.sum()) if w.sum() > 0 else float(tw.mean())
        if p.drift and self._fit is not None and self._fit.rate != 0.0:
            # rotate the IMU signal by the drift relative to t_ref: delta(t) = delta(t_ref) + rate (t - t_ref)
            ang = self._fit.rate * (tw - t_ref)
            c, s = np.cos(ang), np.sin(ang)
            a = np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1], a[:, 2]])
        coeffs = cost_coefficients(a, r)
        res.horizontal_acc = float(np.sqrt(np.mean(np.sum(r[:, :2] ** 2, axis=1))))
        ea = float(np.sum(a[:, :2] ** 2))
        er = float(np.sum(r[:, :2] ** 2))
        res.coherence = float(math.hypot(coeffs[1], coeffs[2]) / math.sqrt(ea * er)) if ea > 0 and er > 0 else 0.0
        if still and res.horizontal_acc < p.still_motion_acc:
            return res  # no motion: the estimate holds
        if res.horizontal_acc < p.min_horizontal_acc:
            res.verdict = Verdict.LOW_EXCITATION
            return res
        if res.coherence < p.min_coherence:
            res.verdict = Verdict.INCOHERENT
            return res

        pred = self._predict_unwrapped(t_ref)
        deg = math.pi / 180.0
        if p.solver == Solver.CLOSED:
            est = closed_form_delta(coeffs)
        elif self.converged and pred is not None:
            est = one_step(coeffs, pred, p.fine_halfwidth_deg * deg, p.fine_step_deg * deg)  # Eq. 8
        else:
            est = two_step(coeffs, p.coarse_step_deg * deg, p.fine_halfwidth_deg * deg, p.fine_step_deg * deg)
        if pred is not None:
            est = pred + float(wrap_angle(est - pred))  # unwrap next to the prediction
            if self.rebasing:
                # the first estimate in the re-anchored frame: the estimates before the gap were
                # in the old frame (off by the re-anchoring error), so they go; the drift rate stays
                self.rebasing = False
                self.history.clear()
                self._fit = replace(self._fit, t0=t_ref, delta0=est, t_last=t_ref)
                pred = est
            elif self.converged and abs(est - pred) > p.outlier_deg * deg:
                self.rejected += 1
                if self.rejected >= p.reconverge_after:
                    self.converged = False
                    self.run = 0
                    self.history.clear()
                    self._fit = _Fit(t_ref, est, 0.0, t_ref)
                res.verdict, res.estimate, res.t_ref = Verdict.OUTLIER, est, t_ref
                res.converged = self.converged
                return res
        if p.lag_compensation and not p.zero_phase:
            t_ref -= group_delay(p.acc_cutoff_hz, self.fs_robot, p.filter_order)
        self.rejected = 0
        self._accept(t_ref, est, length)
        res.verdict, res.estimate, res.t_ref = Verdict.ACCEPTED, est, t_ref
        res.offset = self.offset(t_now)
        res.converged = self.converged
        return res

    def _accept(self, t_ref: float, est: float, length: float) -> None:
        p = self.p
        deg = math.pi / 180.0
        prev = self.history[-1] if self.history else None
        if prev is not None:
            step = est - prev[1] - (self._fit.rate if (p.drift and self._fit) else 0.0) * (t_ref - prev[0])
            agree = abs(step) <= p.converge_tol_deg * deg  # a noisy short-window rate: either agreement counts
            agree = agree or (p.converging_rate and not self.converged and abs(est - prev[1]) <= p.converge_tol_deg * deg)
            self.run = self.run + 1 if agree else 1
        else:
            self.run = 1
        self.history.append((t_ref, est, length))
        if len(self.history) > 64:
            del self.history[:-64]
        if not self.converged and self.run >= p.converge_count:
            self.converged = True
        self._fit = self._fit_line(t_ref, est)

    def _fit_line(self, t_ref: float, est: float) -> _Fit:
        p = self.p
        if not p.drift:
            return _Fit(t_ref, est, 0.0, t_ref)
        # by default only full-length windows: the short start-up windows are the noisiest
        converging = p.converging_rate and not self.converged
        min_window = p.first_window_s if converging else p.rate_min_window_s
        min_span = 2 * p.step_s if converging else 10.0
        h = np.array([x[:2] for x in self.history
                      if x[0] >= t_ref - p.rate_history_s and x[2] >= min_window - 1e-6]).reshape(-1, 2)
        rate = self._fit.rate if self._fit is not None else 0.0
        if len(h) >= 3 and h[-1, 0] - h[0, 0] >= min_span - 1e-6:
            tt = h[:, 0] - t_ref
            A = np.column_stack([np.ones_like(tt), tt])
            (c0, c1), *_ = np.linalg.lstsq(A, h[:, 1], rcond=None)
            lim = p.max_rate_deg_s * math.pi / 180.0
            rate = float(np.clip(c1, -lim, lim))
            return _Fit(t_ref, float(c0), rate, t_ref)
        return _Fit(t_ref, est, rate, t_ref)

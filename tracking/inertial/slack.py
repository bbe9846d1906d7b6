"""Rope-slack detection for an end-effector (cable) robot.

Both cuffs sit on the rigid forearm, so the distance between the wrist cuff and the
proximal cuff is nearly constant. A slack rope pays out more length than the cuff's true
distance from the outlet, which moves the computed cuff along the rope (and the elbow of
Eq. 13 with it): the cuff distance changes. A robot sample whose cuff distance deviates
from the running median of the accepted samples' distances by more than the threshold
max(``tolerance_m`` (1.5 cm), ``n_sigma`` (4) robust standard deviations of those distances,
1.4826 MAD) is flagged ``rope_slack`` and must not be used for the elbow or the heading.
(The robust spread keeps a robot with noisy deflection sensors, whose cuff distance scatters
by ~0.5 cm, from being flagged all the time.)

The running median and spread are those of the last ``history`` accepted distances,
recomputed every ``every`` samples (cheap at 25 Hz). The check starts once ``min_samples`` distances
are known. A deviation that persists for ``accept_after_s`` (the cuffs were re-strapped)
becomes the new reference.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from operator import mul
from typing import Callable

import numpy as np

from tracking.inertial.slack_line import LINE_COLUMNS, ReferenceLine
from tracking.rope_geometry import direction_from_tilt


def cuff_distance(wrist_cuff: np.ndarray, proximal_cuff: np.ndarray) -> float:
    """Distance between the two cuffs, m (positions (3,) m in the robot frame)."""
    (wx, wy, wz), (px, py, pz) = _floats(wrist_cuff), _floats(proximal_cuff)
    dx, dy, dz = wx - px, wy - py, wz - pz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def median(values: list[float]) -> float:
    """The median of finite floats (np.median's value: the middle one, or the mean of the
    two middle ones), in Python: the detectors' robust scales take it of 125 values every 25
    robot samples, where numpy's wrapper costs more than the sorting."""
    v = sorted(values)
    h = len(v) // 2
    return v[h] if len(v) % 2 else (v[h - 1] + v[h]) / 2.0


class RopeSlackDetector:
    """``check(t, wrist_cuff, proximal_cuff)`` -> True when the sample is slack (reject it)."""

    def __init__(self, tolerance_m: float = 0.015, history: int = 125, every: int = 25, min_samples: int = 25,
                 accept_after_s: float = 5.0, n_sigma: float = 4.0):
        if not (tolerance_m > 0 and history >= min_samples >= 1 and every >= 1):
            raise ValueError("RopeSlackDetector: expected tolerance_m > 0 and history >= min_samples >= 1")
        self.tolerance_m = float(tolerance_m)
        self.accept_after_s = float(accept_after_s)
        self.n_sigma = float(n_sigma)
        self.every = int(every)
        self.min_samples = int(min_samples)
        self._d = np.zeros(int(history))
        self.rejected = 0  # samples flagged so far
        self.reset()

    def reset(self) -> None:
        self._n = 0  # distances stored
        self._since = 0  # accepted since the median was computed
        self.median: float | None = None
        self.threshold = self.tolerance_m
        self._slack_since: float | None = None

    def _store(self, d: float) -> None:
        self._d[self._n % len(self._d)] = d
        self._n += 1
        self._since += 1
        if self._n >= self.min_samples and (self.median is None or self._since >= self.every):
            d = self._d[:min(self._n, len(self._d))].tolist()
            self.median = median(d)
            sigma = 1.4826 * median([abs(x - self.median) for x in d])
            self.threshold = max(self.tolerance_m, self.n_sigma * sigma)
            self._since = 0

    def check(self, t: float, wrist_cuff: np.ndarray, proximal_cuff: np.ndarray) -> bool:
        d = cuff_distance(wrist_cuff, proximal_cuff)
        if self.median is not None and abs(d - self.median) > self.threshold:
            if self._slack_since is None:
                self._slack_since = t
            if t - self._slack_since < self.accept_after_s:
                self.rejected += 1
                return True
            self.reset()  # a lasting change of the cuff distance: the new distance is the reference
        self._slack_since = None
        self._store(d)
        return False


# ----------------------------------------------------------------------------- IMU and robot


HYPOTHESES = ("wrist", "proximal", "both")  # the slack signatures' order
MIN_CUFF_DISTANCE_M = 0.01  # cuffs closer than this: the source reports no rope geometry


def implied_shoulder(elbow: np.ndarray, x_A: np.ndarray, l_A: float) -> list[float]:
    """Eq. S1 (= Eq. 12): the shoulder [x, y, z] m that the robot's elbow (3,) m and the
    IMU's unit upper-arm axis x_A (3,) in R imply, l_A m the upper-arm length. Components of
    x_A that are NaN (no heading yet: x and y) stay NaN. (Scalars: this runs per robot
    sample.)"""
    (ex, ey, ez), (ax, ay, az) = _floats(elbow), _floats(x_A)
    return [ex - l_A * ax, ey - l_A * ay, ez - l_A * az]


def _floats(v) -> list[float]:
    """A small vector as Python floats (an ndarray's ``tolist``, a sequence as it is)."""
    return v.tolist() if isinstance(v, np.ndarray) else list(v)


def _lines_at_zero(tt: list[float], columns: list) -> list[float]:
    """The least-squares lines through each of ``columns`` (value sequences as long as tt,
    >= 2, every value finite) at times tt, evaluated at tt = 0: mean(v) - slope mean(tt),
    slope = sum(dt v) / sum(dt^2) with dt = tt - mean(tt) (sum(dt) = 0). Scalars, the times'
    part once for every column: 0.5 s of 25-Hz rows per robot sample."""
    n = len(tt)
    tm = sum(tt) / n
    dt = [x - tm for x in tt]
    var = sum(map(mul, dt, dt))
    sdt = sum(dt)
    out = []
    for v in columns:
        vm = sum(v) / n
        out.append(vm - (sum(map(mul, dt, v)) - vm * sdt) / var * tm if var > 0 else vm)
    return out


def line_prediction(t, values, t_eval: float) -> list[float]:
    """Eq. S2: per column of values (N rows of k; a list of rows or an (N, k) array), the
    least-squares line through its finite rows at times t (N,) s, evaluated at t_eval; NaN
    for a column with fewer than 2 finite rows."""
    tt = [x - t_eval for x in _floats(t)]
    columns = list(zip(*_floats(values)))
    if len(tt) >= 2 and math.isfinite(sum(map(sum, columns))):
        return _lines_at_zero(tt, columns)  # every row finite: the common case, per robot sample
    full = [j for j, col in enumerate(columns) if math.isfinite(sum(col))] if len(tt) >= 2 else []
    out = [math.nan] * len(columns)
    for j, v in zip(full, _lines_at_zero(tt, [columns[j] for j in full]) if full else ()):
        out[j] = v
    for j in set(range(len(columns))) - set(full):  # before the heading is known: x, y NaN
        ok = [i for i, x in enumerate(columns[j]) if math.isfinite(x)]
        if len(ok) >= 2:
            out[j] = _lines_at_zero([tt[i] for i in ok], [[columns[j][i] for i in ok]])[0]
    return out


def rope_directions(deflection: np.ndarray | None) -> list[tuple[float, float, float]]:
    """Unit directions (2 x 3) outlet to cuff of the wrist and proximal ropes, from the
    sample's deflection angles (2, 2) rad (``tracking.rope_geometry.direction_from_tilt``,
    in scalars: it runs per robot sample); straight down without them."""
    if deflection is None:
        return [(0.0, 0.0, -1.0), (0.0, 0.0, -1.0)]
    rows = []
    for alpha, beta in np.asarray(deflection, float).reshape(2, 2).tolist():
        tx, ty = math.tan(alpha), math.tan(beta)
        n = math.sqrt(tx * tx + ty * ty + 1.0)
        rows.append((tx / n, ty / n, -1.0 / n))
    return rows


def slack_signatures(wrist: np.ndarray, proximal: np.ndarray, elbow: np.ndarray, u) -> list[tuple[float, ...]]:
    """Eq. S3: how the robot's elbow (Eq. 13), the cuff distance and the wrist cuff move per
    metre of excess rope, 3 rows of 7 (elbow x, y, z, cuff distance, wrist cuff x, y, z):
    rows wrist rope, proximal rope, both by the same excess (``HYPOTHESES``). wrist,
    proximal, elbow: (3,) m as the robot reports them; u: 2 x 3 rope directions
    (``rope_directions``). l_p = |e - P| is the robot's own, d = |P - W|, f = (P - W)/d:
    de/dP = I + (l_p/d)(I - f f^T), de/dW = -(l_p/d)(I - f f^T); dd/dP = f^T, dd/dW = -f^T;
    dW/dW = I (the wrist cuff moves by the whole excess along its rope), dW/dP = 0."""
    (wx, wy, wz), (px, py, pz), (ex, ey, ez) = (_floats(v) for v in (wrist, proximal, elbow))
    fx, fy, fz = px - wx, py - wy, pz - wz
    d = math.sqrt(fx * fx + fy * fy + fz * fz)
    fx, fy, fz = fx / d, fy / d, fz / d
    k = math.sqrt((ex - px) ** 2 + (ey - py) ** 2 + (ez - pz) ** 2) / d
    (uwx, uwy, uwz), (upx, upy, upz) = _floats(u) if isinstance(u, np.ndarray) else u
    fw, fp = fx * uwx + fy * uwy + fz * uwz, fx * upx + fy * upy + fz * upz  # f . u
    # (I - f f^T) u = u - f (f . u), per component (scalars: this runs per robot sample)
    a_w = (-k * (uwx - fx * fw), -k * (uwy - fy * fw), -k * (uwz - fz * fw), -fw, uwx, uwy, uwz)
    a_p = (upx + k * (upx - fx * fp), upy + k * (upy - fy * fp), upz + k * (upz - fz * fp), fp, 0.0, 0.0, 0.0)
    return [a_w, a_p, tuple(x + y for x, y in zip(a_w, a_p))]


def slack_scores(residual, sigma, signatures) -> tuple[list[float], list[float]]:
    """Eq. S4-S5: per hypothesis (rows of signatures, H x k, m/m), the excess eps_h (m) that
    explains the residual (k,) m best (the implied shoulder's x, y, z, the cuff distance's
    and the wrist cuff's x, y, z), weighted by its sd sigma (k,) m,
    and its score lambda_h (sd units; one-sided, slack only adds rope). NaN components of
    the residual (no heading) are left out."""
    r, sd = _floats(residual), _floats(sigma)
    rows = _floats(signatures) if isinstance(signatures, np.ndarray) else signatures
    seen = [j for j, x in enumerate(r) if math.isfinite(x)]
    if not seen:
        return [0.0] * len(rows), [0.0] * len(rows)
    y = [r[j] / sd[j] for j in seen]  # scalars: this runs per robot sample
    excess, score = [], []
    for row in rows:
        aa = ay = 0.0
        for j, yj in zip(seen, y):
            a = row[j] / sd[j]
            aa += a * a
            ay += a * yj
        aa = max(aa, 1e-12)
        excess.append(ay / aa)
        score.append(ay / math.sqrt(aa))
    return excess, score


def could_score(residual, sigma, on: float) -> bool:
    """Whether any hypothesis can score ``on`` (sd units) on this residual (k,) m with sds
    sigma (k,) m: every score of Eq. S5 is a unit vector's dot product with y = residual /
    sigma, so none exceeds |y| (Cauchy-Schwarz); a residual smaller than that in norm (the
    common case) needs no scores. NaN components (no heading) are left out, as there."""
    return weighted_norm2(residual, sigma) >= on * on * (1.0 - 1e-9)  # the margin: the scores' own rounding


def reference_prediction(ref: ReferenceLine, t: float, p: "ArmSlackParams") -> list[float]:
    """Eq. S2 at t s from the reference (times t_ref s, rows [x, y, z, d, wx, wy, wz] m):
    the implied shoulder and the cuff distance on the line through the whole reference
    (``reference_s``), evaluated at most ``extrapolate_s`` past its newest time; the wrist
    cuff on the line through its last ``hand_reference_s``, NaN when t is further past it
    (a hand is not extrapolated far)."""
    t_ref, rows = ref.t, ref.s
    newest = t_ref[-1]
    t_eval = min(t, newest + p.extrapolate_s)
    out = ref.line_at(t_eval)  # from the running sums (``slack_line``)
    if out is None:  # a row with a NaN (no heading yet): the line from the rows, column by column
        out = line_prediction(t_ref, [r[:LINE_COLUMNS] for r in rows], t_eval)
    if t - newest > p.hand_reference_s:
        return out + [math.nan] * 3
    hand = ref.hand_line_at(t, p.hand_reference_s)
    if hand is None:  # fewer than two rows there, or a non-finite one
        k = len(t_ref) - 1
        while k > 0 and t_ref[k - 1] >= newest - p.hand_reference_s:
            k -= 1
        if len(t_ref) - k < 2:
            return out + [math.nan] * 3
        hand = line_prediction(t_ref[k:], [r[LINE_COLUMNS:] for r in rows[k:]], t)
    return out + hand


def weighted_norm2(residual, sigma) -> float:
    """|residual / sigma|^2 over the finite components (residual (k,) m, sigma (k,) m)."""
    out = 0.0
    for r, sd in zip(_floats(residual), _floats(sigma)):
        if math.isfinite(r):
            out += (r / sd) ** 2
    return out


def stepped(t: float, residual, last: tuple | None, step_m: float, step_s: float) -> bool:
    """Eq. S7: whether the implied shoulder's residual (its x, y, z of the residual (7,) m
    at t s; NaN components left out) jumped by at least step_m m from the last tested
    sample's (``last``: (time s, residual), None: none) within step_s s. A shoulder (trunk
    and girdle) moves continuously (< 0.3 m/s: at most ~1 cm between 25-Hz samples, and the
    line of Eq. S2 takes out its velocity); excess rope moves the robot's elbow within a
    sample while the IMU's upper arm does not turn accordingly. Without a recent last
    sample the onset is unknown: counted as a step (slack, never taken for a moved shoulder)."""
    if last is None or not 0.0 < t - last[0] <= step_s:
        return True
    jump = 0.0
    for a, b in zip(_floats(residual)[:3], _floats(last[1])[:3]):
        if math.isfinite(a - b):
            jump += (a - b) ** 2
    return jump >= step_m * step_m


def cuff_stepped(t: float, residual, last: tuple | None, u_wrist, step_m: float, step_s: float) -> bool:
    """Eq. S9: whether the wrist cuff's residual (components 4-6 of the residual (7,) m at
    t s, against its short line) moved by at least step_m m along its rope's direction
    u_wrist (3,) (outlet to cuff: excess rope moves the cuff away from the outlet) since the
    last tested sample's (``last``: (time s, residual); None or older than step_s s: no).
    A hand moves continuously, the cuff's line takes out its velocity, and a rope's own
    oscillation moves the cuff across the rope, not along it. (Slack on the wrist rope
    moves the elbow only l_p/d of its excess, a third: 3 cm of it only 1 cm, below what
    Eq. S7 and S6 resolve, but the cuff the whole 3 cm.)"""
    if last is None or not 0.0 < t - last[0] <= step_s:
        return False
    along = sum((a - b) * u for a, b, u in zip(_floats(residual)[4:], _floats(last[1])[4:], _floats(u_wrist)))
    return math.isfinite(along) and along >= step_m


@dataclass(frozen=True)
class ArmSlackParams:
    """reference_s: s of clean implied shoulders behind the reference line (Eq. S2);
    extrapolate_s: s the line goes past the newest clean sample (then it is held);
    hand_reference_s: s of the wrist cuff's own line (the hand moves fast: a short one, and
    none further than this past its newest sample); max_unexplained: the share of a step's
    sd-weighted square that the best slack may leave unexplained (Eq. S10; more: no slack);
    min_reference: clean samples needed before testing; sigma_floor_m: m, least sd of a
    residual component; scale_history, scale_every: clean residuals behind the robust sd
    (1.4826 MAD), recomputed every so many; on_sd / off_sd: score that starts / keeps a
    slack episode; min_elbow_shift_m: m, least elbow displacement flagged (Eq. S6: slack that moves
    the elbow less spoils no shoulder estimate, and is lost in the shoulder's own motion);
    step_m, step_s: an episode whose implied shoulder jumped by at least step_m m against the
    sample at most step_s s before it (Eq. S7: the robot's elbow moved faster than a shoulder
    can while the IMU's upper arm did not turn accordingly) is slack for as long as it lasts;
    accept_after_s: an episode without such a step (the implied shoulder moved continuously:
    the IMU turned with the elbow) lasting this long is a lasting change (a moved shoulder):
    the reference restarts. max_step_episode_s: a step episode lasting this long is released
    (the reference restarts, ``ArmSlackDetector.released``): ropes tensioned by their drives
    (6 N in the paper) are slack for a fraction of a second (the simulator's bursts: 0.5
    s), a slack hold of the fault model lasts up to 15 s, so a step that the rope never
    comes back from in 20 s is no slack but a lasting change slack happens to explain (a
    cuff re-strapped, a sensor moved), and rejecting the robot to the streams' end would
    leave every later cycle unjudged. enabled: False leaves the cuff-distance test alone (the published
    method's, which has no IMU-robot comparison)."""

    enabled: bool = True
    reference_s: float = 0.5
    extrapolate_s: float = 0.3
    min_reference: int = 6
    sigma_floor_m: float = 0.003
    scale_history: int = 125
    scale_every: int = 25
    on_sd: float = 5.0
    off_sd: float = 3.0
    min_elbow_shift_m: float = 0.02
    step_m: float = 0.02
    step_s: float = 0.12
    hand_reference_s: float = 0.1
    max_unexplained: float = 0.5
    accept_after_s: float = 2.0
    max_step_episode_s: float = 20.0


@dataclass
class ArmSlackState:
    """The reference: clean implied shoulders with their cuff distances and wrist cuffs (ref:
    ``slack_line.ReferenceLine``, its t: n times s, s: n rows [x, y, z, d, wx, wy, wz] m, and
    the running sums of Eq. S2's line), the clean residuals behind the sd (rows of 7, m), the sd (7,) m, the running
    episode's start (None: none), its slack (hypothesis index, excess m) fitted to its first
    sample when it began with a step (Eq. S7; None: no step), the last tested sample's time s and residual
    (7,) m, and the excess (m)
    and score per hypothesis (3 each) of the last test whose residual could score
    (``could_score``)."""

    ref: ReferenceLine = field(default_factory=ReferenceLine)
    residuals: list = field(default_factory=list)
    sigma: np.ndarray | None = None
    since_scale: int = 0
    episode_since: float | None = None
    offset: tuple | None = None
    last: tuple | None = None
    excess: list = field(default_factory=lambda: [0.0] * 3)
    score: list = field(default_factory=lambda: [0.0] * 3)


class ArmSlackDetector:
    """``check(t, wrist, proximal, elbow, deflection, x_A, l_A)`` -> True when the robot's
    elbow disagrees with the IMU's upper arm as slack would (reject the sample).
    x_A: (3,) unit upper-arm axis in R from the IMU, x and y NaN before the heading is
    known; None (no IMU): no test. Cuffs at one point (``MIN_CUFF_DISTANCE_M``): no ropes, no test."""

    def __init__(self, params: ArmSlackParams = ArmSlackParams()):
        self.params = params
        self.st = ArmSlackState(sigma=np.full(7, params.sigma_floor_m * 3))
        self.flagged = 0
        self.released: list[float] = []  # times s at which a step episode was released (max_step_episode_s)

    def reset(self) -> None:
        self.st = ArmSlackState(sigma=self.st.sigma)

    def check(self, t: float, wrist, proximal, elbow, deflection, x_A, l_A: float) -> bool:
        p, st = self.params, self.st
        if x_A is None:
            return False  # no IMU
        d = cuff_distance(wrist, proximal)
        if d < MIN_CUFF_DISTANCE_M:
            return False  # no ropes: a source reporting one point (e.g. optical, BROAD)
        s = implied_shoulder(elbow, x_A, l_A)
        s.append(d)
        s += _floats(wrist)
        if st.episode_since is None and st.ref.t and t - st.ref.t[-1] > p.reference_s:
            self.reset()  # a gap of the streams (or a suspicious stretch), not slack: the reference is stale
            st = self.st
        slack = cuff_step = False
        residual = None
        if len(st.ref) >= p.min_reference:
            residual = [a - b for a, b in zip(s, reference_prediction(st.ref, t, p))]
            # the wrist cuff's short line sees only its fast changes: it takes part in a step
            # episode and when the cuff itself stepped along its rope (Eq. S9), not in slack
            # that builds up gradually
            u = rope_directions(deflection)
            cuff_step = cuff_stepped(t, residual, st.last, u[0], p.step_m, p.step_s)
            with_cuff = st.offset is not None or cuff_step
            tested = residual if with_cuff else residual[:4] + [math.nan] * 3
            on = p.off_sd if st.episode_since is not None else p.on_sd
            if could_score(tested, st.sigma, on):
                sig = slack_signatures(wrist, proximal, elbow, u)
                st.excess, st.score = slack_scores(tested, st.sigma, sig)
                for eps, score, (ax, ay, az, _, wx, wy, wz) in zip(st.excess, st.score, sig):
                    # m the elbow moved, or the wrist cuff (the hand the game follows) where
                    # it was tested (Eq. S6)
                    moved = max(ax * ax + ay * ay + az * az, wx * wx + wy * wy + wz * wz if with_cuff else 0.0)
                    shift = eps * math.sqrt(moved)
                    slack = slack or (score >= on and shift >= p.min_elbow_shift_m)
        last, st.last = st.last, None if residual is None else (t, residual)
        if st.offset is not None:
            # a step episode (Eq. S7): slack until the rope is taut, which a residual nearer
            # to 0 than to the slack's effect says (Eq. S8); meanwhile the reference follows
            # the shoulder under the slack, the implied one less that effect
            if t - st.episode_since >= p.max_step_episode_s:
                self.released.append(t)  # no slack lasts this long: the reference restarts from here
                self.reset()
                self._add(t, s)
                return False
            h, eps = st.offset
            o = [eps * a for a in slack_signatures(wrist, proximal, elbow, rope_directions(deflection))[h]]
            if residual is None or weighted_norm2([a - b for a, b in zip(residual, o)], st.sigma) \
                    < weighted_norm2(residual, st.sigma):
                self._add(t, [a - b for a, b in zip(s, o)])
                self.flagged += 1
                return True
            self.reset()  # taut again: the reference restarts from the clean samples
            st, slack, residual = self.st, False, None
        if slack:
            if st.episode_since is None:
                st.episode_since = t
                if cuff_step or stepped(t, residual, last, p.step_m, p.step_s):
                    # the rope(s) and excess (m) that explain the step best, the wrist cuff's
                    # components included (a step: its short line is fresh): what the slack is
                    excess, score = slack_scores(residual, st.sigma, sig)
                    h = max(range(len(score)), key=score.__getitem__)
                    o = [excess[h] * a for a in sig[h]]
                    if weighted_norm2([a - b for a, b in zip(residual, o)], st.sigma) \
                            > p.max_unexplained * weighted_norm2(residual, st.sigma):
                        # no slack explains the step (Eq. S10): a rope taut again after slack
                        # that the reference took in (after a gap of the streams), not slack
                        self.reset()
                        self._add(t, s)
                        return False
                    st.offset = (h, excess[h])
                    self.flagged += 1
                    return True
            if t - st.episode_since < p.accept_after_s:
                self.flagged += 1
                return True
            self.reset()  # a lasting change that the IMU agrees with (no step): restart from here
            return False
        st.episode_since = st.offset = None
        if self._add(t, s) and residual is not None:
            self._scale(residual)
        return False

    def _add(self, t: float, s: list[float]) -> bool:
        """Add the implied shoulder and cuff distance s (4,) m at t s to the reference
        (False: not newer than its newest)."""
        return self.st.ref.add(t, s, self.params.reference_s)

    def _scale(self, residual: list[float]) -> None:
        p, st = self.params, self.st
        st.residuals.append(residual)
        if len(st.residuals) > p.scale_history:
            st.residuals.pop(0)
        st.since_scale += 1
        if st.since_scale >= p.scale_every and len(st.residuals) >= p.scale_every:
            for j, column in enumerate(zip(*st.residuals)):
                c = [x for x in column if math.isfinite(x)]
                if len(c) >= p.scale_every:  # x, y: once the heading is known
                    m = median(c)
                    st.sigma[j] = max(1.4826 * median([abs(x - m) for x in c]), p.sigma_floor_m)
            st.since_scale = 0


class InertialSlack:
    """Both tests of the inertial tracker: the cuff distance (``RopeSlackDetector``,
    tolerance_m) and the robot's elbow against the IMU's upper arm (``ArmSlackDetector``).
    ``check(t, sample, x_A, l_A)`` -> True when the robot sample is slack. hold: called
    (flag, t, detail) when a step episode is released (flag ``slack_released``; the stream
    guard's ``hold``: the state says so), None: not told."""

    def __init__(self, tolerance_m: float, params: ArmSlackParams = ArmSlackParams(),
                 hold: Callable[[str, float, str], None] | None = None):
        self.cuff = RopeSlackDetector(tolerance_m)
        self.arm = ArmSlackDetector(params)
        self._hold = hold

    def reset(self) -> None:
        self.cuff.reset()
        self.arm.reset()

    def check(self, t: float, sample, x_A, l_A: float) -> bool:
        """sample: a ``tracking.hal.RobotSample``; x_A, l_A: as ``ArmSlackDetector.check``."""
        cuff = self.cuff.check(t, sample.wrist_cuff, sample.proximal_cuff)
        if not self.arm.params.enabled:
            return cuff
        arm = self.arm.check(t, sample.wrist_cuff, sample.proximal_cuff, sample.elbow, sample.deflection, x_A, l_A)
        if self._hold is not None and self.arm.released and self.arm.released[-1] == t:
            self._hold("slack_released", t, f"robot: rope slack for {self.arm.params.max_step_episode_s:g} s "
                                            f"without the rope seen taut: taken as a lasting change at {t:.2f} s")
        return cuff or arm

"""Compensation detection: motion cycles from measured data and the therapist's rule
(Passon et al. 2020, section 3.4 and 4.3.5).

Cycles are segmented from the hand's progress along the exercise path, measured by the
robot's wrist cuff (never the simulation's truth): ``tracking.segmentation`` says what
counts as a cycle and what as an interruption (the lead-in, going back, stops and rests,
outages). The judge judges the cycles only, each on its moving time: its idle stretches are
left out (``CycleVerdict.idle_s`` says how long).

The rule: a cycle is compensatory when the estimated shoulder is farther than
``radius`` (10 cm) from the nominal position for more than ``fraction_outside`` (20 %) of
the cycle; for non-cyclic exercises, when it stays outside longer than ``time_outside``
(1 s) at a stretch. Thresholds come from ``CompensationThresholds``, which the game's
settings embed. Only samples whose state is ``usable`` count; a cycle with less than
``min_usable`` of its time usable gets the verdict "unjudged", and so does a non-cyclic one
whose stretch outside ran into a loss of the estimate (slack, a lost stream) that may have
carried it past ``time_outside`` (``possible_longest_run``): what the judge could not see
never makes a cycle proper.

A verdict the estimate's ``uncertainty`` (1 cm) could turn is not given: ``tracking.verdict_band``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np

from tracking import reasons
from tracking.reasons import Reason
from tracking.segmentation import LAP, RESTART, CycleSegmenter, LapCounter, PathProgress, idle_mask
from tracking.state import UNTRUSTED_FLAGS
from tracking.verdict_band import near_share_reason, near_stretch_reason, verdict_within

__all__ = ["PROPER", "COMPENSATORY", "UNJUDGED", "CompensationThresholds", "CycleVerdict", "CycleJudge",
           "judge_cycle", "LAP", "RESTART", "CycleSegmenter", "LapCounter", "PathProgress", "idle_mask"]

PROPER = "proper"
COMPENSATORY = "compensatory"
UNJUDGED = "unjudged"


@dataclass(frozen=True)
class CompensationThresholds:
    """The therapist's thresholds. radius: m; fraction_outside: 0..1 of a cycle;
    time_outside: s (non-cyclic exercises); min_usable: 0..1 of a cycle with estimates.
    uncertainty: m, the estimate's (not the therapist's): its displacement error over a cycle
    (``tracking.verdict_band``; 0: the plain rule). 1 cm: twice the 95th percentile of the
    default tracker's per-cycle error on S1-S3, S5, about S4's (docs/inertial.md)."""

    radius: float = 0.10
    fraction_outside: float = 0.20
    time_outside: float = 1.0
    min_usable: float = 0.5
    uncertainty: float = 0.01

    def __post_init__(self) -> None:
        checks = (("radius", 0.005, 1.0), ("fraction_outside", 0.0, 1.0), ("time_outside", 0.0, 600.0),
                  ("min_usable", 0.0, 1.0), ("uncertainty", 0.0, 0.1))
        for name, lo, hi in checks:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
                raise ValueError(f"CompensationThresholds.{name}: expected a number in [{lo}, {hi}], got {v!r}")


@dataclass(frozen=True)
class CycleVerdict:
    """The verdict of one cycle. Times s; fraction_outside of the usable time; time_outside:
    total s outside; longest_outside: longest stretch outside, s; max_displacement: m."""

    index: int
    t_start: float
    t_end: float
    verdict: str
    fraction_outside: float
    time_outside: float
    longest_outside: float
    max_displacement: float
    usable_fraction: float
    reason: str  # English (reasons.render of ``reasons``)
    idle_s: float = 0.0  # s of idle stretches in the cycle, left out of the judgement
    reasons: tuple[Reason, ...] = ()  # the reason as codes (the game renders them in its language)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["reasons"] = [r.to_dict() for r in self.reasons]
        return d


def sample_durations(t: np.ndarray, t_end: float | None = None) -> np.ndarray:
    """Time each sample stands for (s): the gap to the next sample, the last one up to
    t_end (or the median gap)."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return t
    d = np.diff(t)
    last = (t_end - t[-1]) if t_end is not None and t_end > t[-1] else (np.median(d) if len(d) else 0.0)
    return np.append(d, last)


def longest_run(mask: np.ndarray, dt: np.ndarray) -> float:
    """Longest duration (s) of consecutive True samples."""
    if not mask.any():
        return 0.0
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    starts = np.flatnonzero(np.diff(m) == 1)
    ends = np.flatnonzero(np.diff(m) == -1)
    c = np.concatenate([[0.0], np.cumsum(dt)])
    return float(np.max(c[ends] - c[starts]))


def possible_longest_run(outside: np.ndarray, unknown: np.ndarray, dt: np.ndarray) -> float:
    """Longest duration (s) a stretch of ``outside`` samples may have lasted: each run of
    them joined with the ``unknown`` samples (no usable estimate) next to it, since where the
    estimate was lost the shoulder may have stayed outside. outside, unknown (N,) bool
    (disjoint), dt (N,) s; 0 without outside samples."""
    maybe = np.asarray(outside, bool) | np.asarray(unknown, bool)
    if not np.any(outside):
        return 0.0
    m = np.concatenate([[False], maybe, [False]]).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
    c = np.concatenate([[0.0], np.cumsum(dt)])
    n_out = np.concatenate([[0], np.cumsum(np.asarray(outside, int))])
    seen = n_out[ends] - n_out[starts] > 0  # runs with an outside sample in them
    return float(np.max((c[ends] - c[starts])[seen]))


def judge_cycle(t: np.ndarray, displacement: np.ndarray, thresholds: CompensationThresholds, cyclic: bool = True,
                index: int = 0, t_start: float | None = None, t_end: float | None = None,
                idle: np.ndarray | None = None) -> CycleVerdict:
    """The rule on one cycle. t (N,) s; displacement (N,) m of the estimated shoulder from
    the nominal one, NaN where no usable estimate exists; idle (N,) bool: samples of idle
    stretches (``idle_mask``), left out (None: none). A verdict the estimate's
    ``thresholds.uncertainty`` could turn is not given (``tracking.verdict_band``)."""
    t = np.asarray(t, dtype=float)
    disp = np.asarray(displacement, dtype=float)
    t0 = float(t[0]) if t_start is None and len(t) else float(t_start or 0.0)
    t1 = float(t[-1]) if t_end is None and len(t) else float(t_end or t0)
    dt = sample_durations(t, t1)
    idle_s = 0.0
    if idle is not None and idle.any():
        idle_s = float(dt[idle].sum())
        dt = np.where(idle, 0.0, dt)
    usable = np.isfinite(disp)
    total = float(dt.sum())
    usable_t = float(dt[usable].sum())
    usable_fraction = usable_t / total if total > 0 else 0.0
    seen = np.where(usable, disp, 0.0)
    unknown = ~usable & (dt > 0)

    def outside_at(r: float) -> np.ndarray:
        return usable & (seen > r)

    def share_at(r: float) -> float:
        return float(dt[outside_at(r)].sum()) / usable_t if usable_t > 0 else 0.0

    def stretch_at(r: float) -> bool | None:  # the non-cyclic rule with radius r
        out = outside_at(r)
        if longest_run(out, dt) > thresholds.time_outside:
            return True
        return False if possible_longest_run(out, unknown, dt) <= thresholds.time_outside else None

    r, u = thresholds.radius, thresholds.uncertainty
    outside = outside_at(r)
    time_out = float(dt[outside].sum())
    frac = time_out / usable_t if usable_t > 0 else 0.0
    longest = longest_run(outside, dt)
    maxd = float(np.nanmax(disp)) if usable.any() else float("nan")
    if usable_fraction < thresholds.min_usable or usable_t <= 0:
        comp, why = None, [Reason(reasons.UNUSABLE, {"usable_pct": 100 * usable_fraction})]
    elif cyclic:
        comp = verdict_within(lambda x: share_at(x) > thresholds.fraction_outside, r, u)
        why = [near_share_reason(share_at, r, u, thresholds.fraction_outside) if comp is None else
               Reason(reasons.OUTSIDE_SHARE_OVER if comp else reasons.OUTSIDE_SHARE_WITHIN,
                      {"radius_cm": r * 100, "outside_pct": 100 * frac,
                       "allowed_pct": 100 * thresholds.fraction_outside, "max_cm": 100 * maxd})]
    else:
        # a stretch outside that ran into a loss of the estimate may have gone on: not proper
        comp = verdict_within(stretch_at, r, u)
        possible = lambda x: possible_longest_run(outside_at(x), unknown, dt)
        moving_s = float(dt.sum())
        if comp is False and moving_s <= thresholds.time_outside and longest > 0:
            # no stretch in a cycle this short can be longer than allowed, so "proper" would
            # only say the cycle was short: a lean that began before it may have gone on
            comp, why = None, [Reason(reasons.OUTSIDE_CYCLE_SHORT, {"radius_cm": r * 100, "longest_s": longest,
                                                                     "cycle_s": moving_s,
                                                                     "allowed_s": thresholds.time_outside})]
        elif comp is None and stretch_at(r) is None:
            why = [Reason(reasons.OUTSIDE_STRETCH_CUT, {"radius_cm": r * 100, "longest_s": longest,
                                                         "lost_s": possible(r) - longest,
                                                         "allowed_s": thresholds.time_outside})]
        else:
            why = [near_stretch_reason(lambda x: longest_run(outside_at(x), dt), possible, r, u, thresholds.time_outside)
                   if comp is None else
                   Reason(reasons.OUTSIDE_STRETCH_OVER if comp else reasons.OUTSIDE_STRETCH_WITHIN,
                          {"radius_cm": r * 100, "longest_s": longest, "allowed_s": thresholds.time_outside,
                           "max_cm": 100 * maxd})]
    verdict = UNJUDGED if comp is None else COMPENSATORY if comp else PROPER
    if idle_s > 0:
        why.append(Reason(reasons.IDLE_LEFT_OUT, {"idle_s": idle_s}))
    reason = reasons.render(why)
    return CycleVerdict(index, t0, t1, verdict, frac, time_out, longest, maxd, usable_fraction, reason, idle_s,
                        tuple(why))


class CycleJudge:
    """Feed it every TrackingState (and the robot's wrist cuff position, default
    ``state.hand``); it emits a CycleVerdict when a cycle ends. thresholds: the therapist's
    ``CompensationThresholds`` (None: the defaults).

    ``push(state, wrist=None)``: the point followed along the path is ``wrist`` when given
    (used as is, e.g. the game's palm estimate), else the palm estimated from the state:
    ``state.hand`` (the robot's wrist cuff) extrapolated ``hand_offset`` (m, default 0.10:
    wrist cuff to palm centre) along the forearm (elbow to wrist cuff). path: a path of ``tracking.paths`` (``point_at``, ``cyclic``): its
    progress is followed continuously (``PathProgress``) and counted in laps
    (``LapCounter``: the module docstring's cycles and interruptions); or give ``progress``
    (a callable points (N, 3) -> phase in [0, 1)) and ``cyclic`` (``CycleSegmenter``).
    Samples of idle stretches (``idle_s`` s with less than ``idle_progress`` laps of
    forward progress; following a path, shares of its length) are left out of the cycle's
    judgement. start_m: m; judging begun with the point this near the path's start
    (horizontally; reaching: home) begins at it and the first lap is cycle 1; begun farther,
    the stretch to the first boundary is the lead-in (``warming_up``). The palm estimate of
    a hand parked at the start is a few cm off it; 5 cm is about the level's path band, 4 %
    of the rectangle's lap.
    ``verdicts`` lists all verdicts so far; ``time_outside_now`` is the current stretch
    outside the tolerance (s), for the biofeedback indicator.

    accept_converging: also judge with shoulder estimates published while the heading is
    still converging (status CONVERGING, estimate defined); else only ``state.usable``
    states count. Either way states without a shoulder, with an untrusted flag
    (``tracking.state.UNTRUSTED_FLAGS``: IMU lost, heading uncertain) or LOST do not.
    """

    def __init__(self, thresholds: CompensationThresholds | None = None, path: Any = None, *,
                 progress: Callable | None = None, cyclic: bool | None = None, min_cycle_s: float = 1.0,
                 accept_converging: bool = True, hand_offset: float = 0.10, idle_s: float = 3.0,
                 idle_progress: float = 0.03, start_m: float = 0.05):
        self.accept_converging = bool(accept_converging)
        self.idle_s, self.idle_progress = float(idle_s), float(idle_progress)
        self.thresholds = thresholds if thresholds is not None else CompensationThresholds()
        self.hand_offset = float(hand_offset)
        self.min_cycle_s = float(min_cycle_s)
        self.cyclic = bool(getattr(path, "cyclic", True) if cyclic is None else cyclic)
        self.start_m = float(start_m)
        self._follow: PathProgress | None = None
        self._start_point: np.ndarray | None = None
        if progress is None:
            if path is None:
                raise ValueError("CycleJudge: give a path (with point_at() or progress()) or a progress callable")
            if hasattr(path, "point_at"):
                self._follow = PathProgress(path)
                self._start_point = np.asarray(path.point_at(np.zeros(1)), dtype=float).reshape(3)
            else:
                progress = path.progress
        self._progress = progress
        self.segmenter = CycleSegmenter(self.cyclic, min_cycle_s=min_cycle_s)
        # reaching: the strokes out and back meet at home, where the progress may jump back
        self.laps = LapCounter(min_cycle_s, back_tol=0.1 if self.cyclic else math.inf)
        self.verdicts: list[CycleVerdict] = []
        self._t: list[float] = []
        self._d: list[float] = []
        self._p: list[float] = []  # progress (laps; following a path: of its length) per sample, NaN where unknown
        self._t_start: float | None = None
        self._out_since: float | None = None
        self._begun = False  # the lap counter has its first point
        self.time_outside_now = 0.0

    def push(self, state, wrist=None) -> CycleVerdict | None:
        t = float(state.t)
        w = state.hand if wrist is None else wrist
        extrapolate = wrist is None
        d = state.shoulder_displacement if self._usable(state) else None
        d = float("nan") if d is None else float(d)
        if math.isfinite(d) and d > self.thresholds.radius:
            self._out_since = t if self._out_since is None else self._out_since
            self.time_outside_now = t - self._out_since
        else:
            self._out_since = None
            self.time_outside_now = 0.0
        if self._t_start is None:
            self._t_start = t
        event = None
        p = math.nan
        if w is not None and np.all(np.isfinite(w)):
            point = np.asarray(w, dtype=float)
            e = state.elbow
            if extrapolate and self.hand_offset and e is not None and np.all(np.isfinite(e)):
                axis = point - e
                n = float(np.linalg.norm(axis))
                if n > 1e-6:
                    point = point + axis * (self.hand_offset / n)
            if self._follow is not None:
                p = self._follow(point)
                if self._begun:
                    event = self.laps.push(t, p)
                else:
                    self._begun = True
                    near = float(np.hypot(*(point[:2] - self._start_point[:2]))) <= self.start_m
                    self.laps.begin(t, p, at_start=near)
                p = self._follow.along  # (the idle rule measures the distance travelled along the path)
            else:
                event = self.segmenter.push(t, float(self._progress(point.reshape(1, 3))[0]))
                p = self.segmenter.progress if self.cyclic else math.nan
        if event == RESTART:  # an interruption, no cycle: what was gathered since the boundary goes
            self._t, self._d, self._p = [t], [d], [p]
            self._t_start = t
            return None
        if event == LAP and self._t:
            v = self._judge(t)
            self._t, self._d, self._p = [t], [d], [p]
            self._t_start = t
            return v
        self._t.append(t)
        self._d.append(d)
        self._p.append(p)
        return None

    @property
    def warming_up(self) -> bool:
        """True during the lead-in: from wherever the hand was when judging began to the
        first cycle boundary, a partial lap and no cycle (none when the hand began at a
        boundary: parked at the start, its first lap is a whole one)."""
        return self.laps.lead_in if self._follow is not None else self.segmenter.lead_in

    def _judge(self, t_end: float | None) -> CycleVerdict:
        t = np.array(self._t)
        idle = idle_mask(t, np.array(self._p), self.idle_s, self.idle_progress, seen=np.isfinite(self._d))
        v = judge_cycle(t, np.array(self._d), self.thresholds, self.cyclic, index=len(self.verdicts),
                        t_start=self._t_start, t_end=t_end, idle=idle)
        self.verdicts.append(v)
        return v

    def _usable(self, state) -> bool:
        if not self.accept_converging:
            return bool(state.usable)
        return state.shoulder is not None and state.status != "lost" and UNTRUSTED_FLAGS.isdisjoint(state.flags)

    def finish(self, t_end: float | None = None) -> CycleVerdict | None:
        """Judge the incomplete last cycle (e.g. at the end of a non-cyclic session); the
        lead-in is none."""
        if len(self._t) < 2 or self.warming_up:
            return None
        v = self._judge(t_end)
        self._t, self._d, self._p = [], [], []
        return v

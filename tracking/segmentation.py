"""Cycle segmentation: what counts as a cycle and what as an interruption (issue 15).

Cycles are segmented from the hand's progress along the exercise path, measured by the
robot's wrist cuff (never the simulation's truth): the point is followed along the path
continuously (``PathProgress``, laps unwrapped) and counted in laps (``LapCounter``). For
the non-cyclic reaching exercise a cycle (one reach, out and back) ends when the hand is
back near the start after having gone out; a reach is followed on whichever spoke the hand
takes (the patient's target order, not the path's: ``PathProgress``).

What counts as a cycle (closed paths): one whole lap forward, from passing a whole number
of the progress (a *boundary*: the path's start) to passing the next. Interruptions are not
cycles and need not be made up:

- the lead-in: judging begins wherever the hand is. Begun at the start (a hand parked
  there; ``CycleJudge``: the palm within ``start_m`` of the path's start; a bare progress:
  within ``lead_tol`` of a boundary), the first lap is cycle 1. Begun
  anywhere else, the stretch to the first boundary is a partial lap and no cycle (RESTART
  there; ``LapCounter.lead_in`` until then, "warm-up" in the game);
- going back past the lap's start (``back_tol``, a tenth of a lap) abandons the lap; laps
  the wrong way are not counted, and the stretch from where the hand turned forward again
  to the next boundary is no lap either (the next lap starts there);
- stops, fidgeting on the spot and a hand parked anywhere (at the start too): a stretch of
  ``idle_s`` (3 s) or more with less than ``idle_progress`` (3 % of the lap's length, 3.5 cm
  on the rectangle; ``PathProgress.along``) of forward progress is idle (``idle_mask``). A lap with idle stretches is still one cycle, judged
  on its moving time only; an idle stretch on its own never makes a cycle (the lap counter
  counts laps of progress, and idling makes none);
- an outage (no hand position: robot lost, refused samples): the progress is unknown
  there, the lap goes on from where the hand reappears; inside an idle stretch (idle on
  both sides) it is idle too, unless the shoulder estimate is lost with it for more than
  0.5 s (the device lost): such an outage is never idle and no idle stretch spans it (what
  the judge could not see stays unseen: the unusable rule decides).
"""
from __future__ import annotations

import math

import numpy as np

LAP = "lap"  # LapCounter: a whole lap forward ended
RESTART = "restart"  # LapCounter: the stretch since the last boundary is no lap (see the module docstring)


def idle_mask(t: np.ndarray, progress: np.ndarray, idle_s: float, idle_progress: float,
              seen: np.ndarray | None = None, max_outage_s: float = 0.5) -> np.ndarray:
    """Samples in idle stretches: from a sample, the forward progress (running maximum of
    ``progress``, laps) takes longer than ``idle_s`` (s) to grow by ``idle_progress``.
    Samples of unknown progress (NaN: no hand position) are idle when the nearest known
    ones on both sides are, except in an outage: a stretch longer than ``max_outage_s``
    (s) without a usable estimate either (``seen`` (N,) bool False; None: all seen) is
    never idle and no idle stretch spans it, since a device that stalls and resumes where
    it stopped has made no progress over its outage, which is not the patient resting (a
    cycle the judge could not see stays unseen). t, progress (N,); returns (N,) bool."""
    t = np.asarray(t, dtype=float)
    progress = np.asarray(progress, dtype=float)
    known = np.isfinite(progress)
    out = np.zeros(len(t), dtype=bool)
    k = np.flatnonzero(known)
    if len(k) == 0:
        return out
    unseen = np.zeros(len(t), bool) if seen is None else ~np.asarray(seen, bool)
    outage = _long_runs(t, ~known & unseen, max_outage_s)
    n_outage = np.concatenate([[0], np.cumsum(outage)])
    breaks = np.flatnonzero(n_outage[k[1:]] - n_outage[k[:-1]] > 0) + 1  # an outage between two known samples
    for run in np.split(np.arange(len(k)), breaks):
        out[k[run]] = _idle_in_run(t[k[run]], progress[k[run]], idle_s, idle_progress)
    if len(k) < len(t):
        i = np.arange(len(t))
        prev = np.maximum.accumulate(np.where(known, i, -1))
        nxt = np.minimum.accumulate(np.where(known, i, len(t))[::-1])[::-1]
        gap = ~known & ~outage & (prev >= 0) & (nxt < len(t))
        out[gap] = out[prev[gap]] & out[nxt[gap]]
    return out


def _long_runs(t: np.ndarray, mask: np.ndarray, min_s: float) -> np.ndarray:
    """The samples of runs of ``mask`` that span more than ``min_s`` (s): from the run's
    first sample to the sample after its last (the session's last sample: to itself)."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
    out = np.zeros(len(t), dtype=bool)
    for a, b in zip(starts, ends):
        if t[min(b, len(t) - 1)] - t[a] > min_s:
            out[a:b] = True
    return out


def _idle_in_run(t: np.ndarray, progress: np.ndarray, idle_s: float, idle_progress: float) -> np.ndarray:
    """idle_mask over known samples t, progress (M,) with no outage between them."""
    front = np.maximum.accumulate(progress)
    j = np.searchsorted(front, front + idle_progress, side="left")  # first sample that far ahead
    t_next = np.where(j < len(t), t[np.minimum(j, len(t) - 1)], t[-1])
    starts = t_next - t > idle_s
    count = np.zeros(len(t) + 1, dtype=int)
    np.add.at(count, np.flatnonzero(starts), 1)
    np.add.at(count, j[starts], -1)
    return np.cumsum(count[:-1]) > 0


class LapCounter:
    """Whole laps from the continuous progress (laps, unwrapped) along a closed path: the
    rule of the module docstring. ``push(t, progress)`` returns LAP, RESTART or None.

    start_tol: laps; a lap started this little after its boundary is whole. back_tol: laps
    back past the lap's start that abandon it (inf: never). lead_tol: laps; judging begun
    within ``lead_tol`` of a boundary (before or after it) counts as begun at it (when
    ``begin`` is not told). min_cycle_s: least s between two boundaries (noise at a
    boundary cannot end a lap twice). ``lead_in``: True from a beginning off a boundary to
    the first boundary passed forward.
    """

    def __init__(self, min_cycle_s: float = 1.0, start_tol: float = 0.02, back_tol: float = 0.1,
                 lead_tol: float = 0.05):
        self.min_cycle_s = float(min_cycle_s)
        self.start_tol, self.back_tol, self.lead_tol = float(start_tol), float(back_tol), float(lead_tol)
        self.reset()

    def reset(self) -> None:
        self._done: int | None = None  # the boundary the lap in progress started from
        self._low = 0.0  # lowest progress since then
        self._t_boundary = 0.0
        self.lead_in = False

    def begin(self, t: float, progress: float, at_start: bool | None = None) -> None:
        """Start counting at time t with the hand at ``progress`` (laps). at_start: whether
        the hand is at a boundary (None: within ``lead_tol`` of one). At it, the first lap from there is whole (cycle 1); else the stretch to the
        next boundary is the lead-in (RESTART there)."""
        p = float(progress)
        if at_start is None:
            at_start = abs(p - round(p)) <= self.lead_tol
        self.lead_in = not at_start
        self._done = int(round(p)) if at_start else int(math.floor(p))
        self._low = float(self._done) if at_start else p
        self._t_boundary = t

    def push(self, t: float, progress: float) -> str | None:
        if self._done is None:
            self.begin(t, progress)
            return None
        self._low = min(self._low, progress)
        if progress < self._done - self.back_tol:  # back past the lap's start: no lap
            self._done = int(math.floor(progress + self.start_tol))
            self._low = progress
            self._t_boundary = t
            return RESTART
        if progress >= self._done + 1 and t - self._t_boundary >= self.min_cycle_s:
            whole = not self.lead_in and self._low <= self._done + self.start_tol
            self.lead_in = False
            self._done = int(math.floor(progress))
            self._low = float(self._done)  # the next lap starts at the boundary passed
            self._t_boundary = t
            return LAP if whole else RESTART
        return None


class CycleSegmenter:
    """Online cycle boundaries from the progress (phase in [0, 1)) along the path.

    cyclic: the phase is unwrapped (steps wrapped into [-0.5, 0.5)) and counted by a
    ``LapCounter``. Non-cyclic (reaching, phase 0 at the start, 0.5 at the target): a cycle
    ends when the phase falls below ``home`` after having exceeded ``out``; begun beyond
    ``home``, the first return home ends the lead-in, no cycle.
    ``push(t, phase)`` returns LAP when a cycle ended, RESTART when the stretch since the
    last boundary is no cycle, else None.
    """

    def __init__(self, cyclic: bool = True, home: float = 0.08, out: float = 0.35, min_cycle_s: float = 1.0):
        self.cyclic = cyclic
        self.home, self.out = home, out
        self.min_cycle_s = min_cycle_s
        self.laps = LapCounter(min_cycle_s)
        self.reset()

    def reset(self) -> None:
        self._last: float | None = None
        self._cum = 0.0
        self._went_out = False
        self._t_boundary: float | None = None
        self._lead_in = False  # non-cyclic
        self.laps.reset()

    @property
    def progress(self) -> float:
        """The unwrapped progress so far, laps (cyclic)."""
        return self._cum

    @property
    def lead_in(self) -> bool:
        """True from a beginning off the start to the first boundary (module docstring)."""
        return self.laps.lead_in if self.cyclic else self._lead_in

    def push(self, t: float, phase: float) -> str | None:
        if not math.isfinite(phase):
            return None
        if self._t_boundary is None:
            self._t_boundary = t
        if self.cyclic:
            if self._last is None:
                self._cum = (phase + 0.5) % 1.0 - 0.5  # start near 0 (just before or after it)
                self._last = phase
                self.laps.begin(t, self._cum)
                return None
            self._cum += (phase - self._last + 0.5) % 1.0 - 0.5
            self._last = phase
            return self.laps.push(t, self._cum)
        if self._last is None:
            self._lead_in = phase > self.home
        self._last = phase
        if self._lead_in and phase < self.home:  # home for the first time: the lead-in ends
            self._lead_in = self._went_out = False
            self._t_boundary = t
            return RESTART
        if phase > self.out:
            self._went_out = True
        elif self._went_out and phase < self.home and t - self._t_boundary >= self.min_cycle_s:
            self._went_out = False
            self._t_boundary = t
            return LAP
        return None


class PathProgress:
    """Continuous progress (cycles, unwrapped) of measured hand points along a path.

    The path (``point_at(phase)``, ``cyclic``; reaching: ``n_targets`` cycles per period) is
    sampled densely once; each new point is matched to the nearest path sample within a
    window around the previous match that reaches further forward than back, so crossings
    (figure eight) and out-and-back strokes (reaching) keep their phase. When the local
    match is poor (> ``reacquire_m``) and a far better one exists elsewhere, it re-acquires
    globally (closed paths only; a reaching session starts at home with the first target). Horizontal distances (the path is horizontal). ``__call__(point) -> phase``.
    """

    def __init__(self, path, samples_per_cycle: int = 256, back: float = 0.05, ahead: float = 0.25,
                 reacquire_m: float = 0.08, tie_m: float = 0.01):
        self.cyclic = bool(getattr(path, "cyclic", True))
        period = int(getattr(path, "n_targets", 1)) if not self.cyclic else 1
        self.n = int(samples_per_cycle)
        self.total = self.n * period
        self.points = np.asarray(path.point_at(np.arange(self.total) / self.n), dtype=float)[:, :2]
        # each sample's share of its cycle's length before it (the phase follows the path's
        # own timing, which stops at the rectangle's corners and at a reach's ends)
        seg = np.linalg.norm(np.roll(self.points, -1, axis=0) - self.points, axis=1).reshape(period, self.n)
        self._share = ((np.cumsum(seg, axis=1) - seg) / np.maximum(seg.sum(axis=1, keepdims=True), 1e-12)).reshape(-1)
        self.back, self.ahead = int(round(back * self.n)), int(round(ahead * self.n))
        # reaching: every reach's spoke at each of its phases (period x n), matched whichever
        # spoke the hand takes
        self._spokes = self.points.reshape(period, self.n, 2).transpose(1, 0, 2) if not self.cyclic else None
        self.reacquire_m = reacquire_m
        self.tie_m = tie_m
        self._idx: int | None = None
        self._cum = 0.0

    def reset(self) -> None:
        self._idx = None
        self._cum = 0.0

    @property
    def along(self) -> float:
        """The progress so far in shares of the path's length (cycles, unwrapped; NaN before
        the first point): the phase's whole cycles plus the share of the cycle's length up
        to the match, so it grows with the distance the hand travels along the path."""
        if self._idx is None:
            return math.nan
        return int(round(self._cum * self.n)) // self.n + float(self._share[self._idx])

    def __call__(self, point) -> float:
        q = np.asarray(point, dtype=float).reshape(-1)[:2]
        if self._idx is None:
            if not self.cyclic:  # a reaching session starts at home with the first target
                self._idx = 0
                self._cum = 0.0
                return self._cum
            # the nearest sample; among near-ties (a crossing) the earliest phase
            d = np.sqrt(np.sum((self.points - q) ** 2, axis=1))
            self._idx = int(np.flatnonzero(d <= d.min() + 0.01)[0])
            self._cum = self._idx / self.n
            return self._cum
        cand = (self._idx + np.arange(-self.back, self.ahead + 1)) % self.total
        if self._spokes is not None:
            return self._reach(q, cand)
        d = np.sqrt(np.sum((self.points[cand] - q) ** 2, axis=1))
        # the most forward of the near-best matches: where strokes overlap (out and back),
        # the motion goes on in phase
        k = int(np.flatnonzero(d <= d.min() + self.tie_m)[-1])
        new = int(cand[k])
        if self.cyclic and d[k] > self.reacquire_m:  # (reaching: the strokes all meet at home)
            dg = np.sqrt(np.sum((self.points - q) ** 2, axis=1))
            g = int(np.argmin(dg))
            if dg[g] < 0.5 * d[k]:
                new = g
        step = (new - self._idx + self.total // 2) % self.total - self.total // 2
        self._idx = new
        self._cum += step / self.n
        return self._cum

    def _reach(self, q: np.ndarray, cand: np.ndarray) -> float:
        """Reaching: the window's phases matched on the spoke nearest the hand at each (the
        strokes of all reaches meet at home, and the target a reach goes to is the
        patient's: the session's order can be any, judging may begin at any reach and a
        target may be skipped; matched on the path's own next spoke, a reach to another one
        lags by up to half a reach and catches up with a jump at the target, where a cycle
        boundary then falls). Progress counts reaches, out and back, whichever the target."""
        j = cand % self.n  # the phases within a reach
        d = np.sqrt(np.sum((self._spokes[j] - q) ** 2, axis=2)).min(axis=1)
        k = int(np.flatnonzero(d <= d.min() + self.tie_m)[-1])  # the most forward near-best, as on a path
        step = k - self.back
        self._idx = int(cand[k])
        self._cum += step / self.n
        return self._cum

"""The exercise being played: path following, cycle bookkeeping and scoring.

An ``Exercise`` consumes the tracker's ``TrackingState`` s in time order. Cycles and their
verdicts come from the compensation judge (``tracking.compensation``: cycles segmented
from the measured hand's progress along the path, the therapist's rule applied to the
estimated shoulder); the exercise adds the scores of each cycle (path accuracy, pace,
smoothness, points), keeps the biofeedback state for the indicator (``game.feedback``),
the target ring moving at the level's pace, and the banner text of the last verdict.

Positions in the robot frame R (m), times in s.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from game import difficulty as diff
from game import scoring
from game.i18n import _, number
from game.feedback import ShoulderFeedback, allowed_time
from game.settings import DEFAULT_CUFF_TO_PALM_M, PatientSettings
from tracking.compensation import UNJUDGED, CycleJudge, CycleVerdict
from tracking.hal import SourceInfo
from tracking import reasons
from tracking.paths import Path
from tracking.reasons import Reason
from tracking.state import TrackingState
from tracking.tracker_config import measured_upper_arm_length

BANNER_S = 3.5  # how long a verdict banner stays up, s
TRAIL_S = 2.0  # hand trail shown in the path view, s


# arm length (upper arm + forearm + palm centre) per upper-arm length, from the segment
# fractions of body height (Winter, Fig. 4.1: 0.186 H, 0.146 H, palm centre at 0.4 x 0.108 H)
ARM_PER_UPPER_ARM = (0.186 + 0.146 + 0.4 * 0.108) / 0.186


def arm_length_estimate(settings: PatientSettings, info: SourceInfo) -> float | None:
    """Arm length (m, shoulder to palm centre) for placing the path from the nominal
    shoulder: ARM_PER_UPPER_ARM x the upper-arm length (the therapist's setting, else the
    device's ``params["upper_arm_length_m"]``), or None when neither is known."""
    l_a = measured_upper_arm_length(info, settings.upper_arm_length_m)
    return None if l_a is None else ARM_PER_UPPER_ARM * float(l_a)


def session_path(level, nominal_shoulder: np.ndarray | None, arm_side: str, centre: np.ndarray | None = None,
                 arm_length: float | None = None) -> Path:
    """The level's path in R for this session.

    centre: (3,) m, the path centre as measured at set-up (the suitcase located in the
    robot frame, Sec. 4.2 of Passon et al. 2020), when known. Else it follows from the
    nominal shoulder (3,) m as ``Level.path_from_shoulder`` places it (the inverse of
    ``Level.place``; arm_length m scales the placement, None = the level's reference arm)."""
    side = 1.0 if arm_side == "right" else -1.0
    if centre is None:
        return level.path_from_shoulder(nominal_shoulder, side, arm_length)
    off = level.geometry.get("centre_offset", [0.0, 0.0])
    base = np.asarray(centre, dtype=float) - np.array([side * off[0], off[1], 0.0])
    return level.make_path(base, side)  # make_path adds the level's centre_offset


def palm_estimate(wrist_cuff: np.ndarray | None, elbow: np.ndarray | None, cuff_to_palm: float) -> np.ndarray | None:
    """Palm centre (3,) m: the wrist cuff extended along the forearm axis (elbow to wrist
    cuff) by ``cuff_to_palm`` m (a straight wrist). The wrist cuff itself without an elbow."""
    if wrist_cuff is None:
        return None
    w = np.asarray(wrist_cuff, dtype=float)
    if elbow is None or cuff_to_palm == 0.0:
        return w
    u = w - np.asarray(elbow, dtype=float)
    n = float(np.linalg.norm(u))
    return w if n < 1e-6 else w + (cuff_to_palm / n) * u


def moving_time(v: CycleVerdict) -> float:
    """A cycle's moving time, s: its length without the idle stretches (``CycleVerdict.idle_s``)."""
    return float(v.t_end) - float(v.t_start) - float(v.idle_s)


def unusable_cause(counts: dict[str, int]) -> Reason | None:
    """The ``why`` reason naming the tracker flags present in at least half of a cycle's
    unusable states (``counts``: flag -> states, "" -> all unusable states), or None."""
    n = counts.get("", 0)
    common = tuple(f for f, k in sorted(counts.items()) if f and n and k >= 0.5 * n)
    return Reason(reasons.UNUSABLE_WHY, {"flags": common}) if common else None


def reason_text(codes: list[dict]) -> str:
    """A cycle's reason (``CycleResult.reason_codes``) in the current language."""
    return reasons.render([Reason(c["code"], c["params"]) for c in codes], translate=_, number=number)


@dataclass
class CycleResult:
    """One judged cycle with its scores (times s, distances m, scores 0..1)."""

    index: int
    t_start: float
    t_end: float
    verdict: str
    reason: str
    time_outside_s: float
    fraction_outside: float
    max_displacement_m: float
    mean_path_distance_m: float
    accuracy: float
    pace: float
    normalized_jerk: float
    smoothness: float
    points: int
    truth_label: str | None = None
    truth_fraction_outside: float | None = None
    truth_max_displacement_m: float | None = None
    longest_outside_s: float | None = None  # longest stretch outside, s (the time rule of reaching)
    sparc: float | None = None  # spectral arc length of the low-passed hand (the smoothness score's input)
    reason_codes: list = field(default_factory=list)  # the reason as codes (tracking.reasons.Reason.to_dict)
    idle_s: float = 0.0  # s of idle stretches in the cycle (left out of verdict and pace): moving time = t_end - t_start - idle_s

    @property
    def proper(self) -> bool:
        return self.verdict == "proper"

    def banner(self, word: str = "Cycle", allowed_fraction: float | None = None,
               allowed_s: float | None = None) -> tuple[str, str]:
        """(headline, detail) for the verdict banner, short enough for large text; word:
        "Cycle" or "Reach". With the therapist's allowed fraction (cyclic) or allowed time
        (reaching) the detail says how far and how long the shoulder left the tolerance
        against what is allowed; else it is the judge's reason."""
        word = _(word)
        if self.verdict == UNJUDGED:
            return (_("{word} {n}: NOT JUDGED").format(word=word, n=self.index), self.reason_shown())
        far = (_("up to {value} cm").format(value=number(100 * self.max_displacement_m, 0))
               if math.isfinite(self.max_displacement_m) else "")
        if self.proper:
            return (_("{word} {n}: PROPER  +{points}").format(word=word, n=self.index, points=self.points),
                    _("shoulder stayed in place ({far})").format(far=far or _("no estimate")))
        # a compensatory cycle earns none (game.scoring)
        head = _("{word} {n}: LEAN LESS - no points").format(word=word, n=self.index)
        if allowed_s is not None and self.longest_outside_s is not None:
            return head, _("shoulder out {out} s at a stretch (allowed {allowed} s), {far}").format(
                out=number(self.longest_outside_s, 1), allowed=number(allowed_s, 1), far=far)
        if allowed_fraction is not None:
            return head, _("shoulder out {out} % of the cycle (allowed {allowed} %), {far}").format(
                out=number(100 * self.fraction_outside, 0), allowed=number(100 * allowed_fraction, 0), far=far)
        return head, self.reason_shown()

    def reason_shown(self) -> str:
        """The judge's reason in the current language (``reason``, English, where the codes
        are missing: results read from older sessions)."""
        return reason_text(self.reason_codes) if self.reason_codes else self.reason

    def to_dict(self) -> dict:
        return asdict(self)


class Exercise:
    """Play state of one level for one patient.

    level: ``tracking.level.Level``. path: the session's path (``session_path``).
    settings: ``game.settings.PatientSettings`` (thresholds, difficulty).
    judge: a ``tracking.compensation.CycleJudge`` (default: the one for this path and these
    thresholds; ``judge_factory(path, settings)`` makes another).
    """

    def __init__(self, level, path: Path, settings: PatientSettings, judge: CycleJudge | None = None,
                 judge_factory: Callable[[Path, PatientSettings], CycleJudge] | None = None):
        self.level = level
        self.path = path
        self.settings = settings
        self.cyclic = bool(getattr(path, "cyclic", True))
        self.hand: np.ndarray | None = None  # latest palm estimate
        self.cuff_to_palm = DEFAULT_CUFF_TO_PALM_M if settings.cuff_to_palm_m is None else settings.cuff_to_palm_m
        d = int(settings.difficulty)
        self.target_cycle_s = level.cycle_time * diff.pace_factor(d)
        self.band = level.tolerance_band * diff.band_factor(d)
        self.tolerance = settings.tolerance_m
        if judge is None:
            judge = (judge_factory or default_judge)(path, settings)
        self.judge = judge
        # one warning delay a session, from the level's pace (not the last cycle's length):
        # the screen, the sound and the report all say the same number
        self.feedback = ShoulderFeedback(self.tolerance, self._allowed_s(self.target_cycle_s))
        self.results: list[CycleResult] = []
        self.t0: float | None = None
        self.t_now = 0.0
        self.cycle_start: float | None = None
        self._t: list[float] = []
        self._hand: list[np.ndarray] = []
        self._banner_until = -math.inf
        ideal_t = np.arange(0.0, self.target_cycle_s + 1e-9, 1.0 / scoring.JERK_RATE_HZ)
        ideal = path.point_at(ideal_t / self.target_cycle_s)  # one cycle of the ideal path at the level's pace
        self.nj_reference = scoring.normalized_jerk(ideal_t, ideal)
        self.sparc_reference = scoring.trajectory_sparc(ideal_t, ideal)
        self.last_state: TrackingState | None = None
        self._unusable: dict[str, int] = {"": 0}  # this cycle's unusable states, by flag ("" = all)
        self.next_target = 0  # reaching: the target of the next reach (after the last one reached)
        self._reached: int | None = None

    def _allowed_s(self, expected_cycle_s: float) -> float:
        s = self.settings
        return allowed_time(self.cyclic, s.fraction_outside, expected_cycle_s, s.time_outside_s)

    # -- progress ------------------------------------------------------------------------
    @property
    def score(self) -> int:
        return sum(r.points for r in self.results)

    @property
    def proper_share(self) -> float | None:
        """Share of the judged cycles (unjudged ones left out) that were proper, or None."""
        judged = [r for r in self.results if r.verdict != UNJUDGED]
        return None if not judged else sum(r.proper for r in judged) / len(judged)

    def finished(self) -> bool:
        """True once the planned cycles are done, or the planned duration has passed."""
        if self.level.duration is not None and self.t0 is not None:
            return self.t_now - self.t0 >= self.level.duration
        return self.level.cycles is not None and len(self.results) >= self.level.cycles

    @property
    def warming_up(self) -> bool:
        """True during the judge's lead-in (``CycleJudge.warming_up``: from wherever the
        hand was to the first cycle boundary, neither judged, scored nor counted; none when
        the hand was parked at the start)."""
        return self.judge.warming_up

    @property
    def cycle_number(self) -> int:
        """The cycle in progress: 0 during the lead-in, then 1, 2, ..."""
        return 0 if self.warming_up else len(self.results) + 1

    def elapsed(self) -> float:
        return 0.0 if self.t0 is None else self.t_now - self.t0

    def target_point(self) -> np.ndarray:
        """Where the hand should be now: the ring moves along the path at the target pace,
        restarting with each cycle the judge starts."""
        start = self.cycle_start if self.cycle_start is not None else (self.t0 or 0.0)
        phase = min((self.t_now - start) / self.target_cycle_s, 0.999)
        if not self.cyclic:
            phase += self.next_target
        return self.path.point_at(phase)

    def trail(self) -> np.ndarray | None:
        """The palm of the last ``TRAIL_S`` s, (N, 3) m (N = 0 when the hand has not been
        seen for that long, e.g. the robot lost), or None before the first palm."""
        if not self._t:
            return None
        k = int(np.searchsorted(np.asarray(self._t[-200:]), self.t_now - TRAIL_S))
        return np.asarray(self._hand[-200:][k:], dtype=float).reshape(-1, 3)

    def banner(self) -> CycleResult | None:
        """The cycle whose verdict is on show, or None."""
        return self.results[-1] if self.results and self.t_now < self._banner_until else None

    # -- update ----------------------------------------------------------------------------
    def update(self, state: TrackingState) -> list[CycleResult]:
        """Consume one state; returns the cycles completed with it."""
        if self.t0 is None:
            self.t0 = state.t
        self.t_now = state.t
        self.last_state = state
        palm = palm_estimate(state.hand, state.elbow, self.cuff_to_palm)
        if palm is not None and not np.all(np.isfinite(palm)):
            palm = None
        self.hand = palm
        if not self.cyclic and palm is not None:
            self._track_target(palm)
        if palm is not None:
            self._t.append(state.t)
            self._hand.append(palm)
        disp = None
        if state.usable and state.nominal_shoulder is not None:
            disp = np.asarray(state.shoulder) - np.asarray(state.nominal_shoulder)
        self.feedback.update(state.t, disp)
        if not state.usable:
            for f in ("",) + (tuple(state.flags or ()) or (f"tracker {state.status}",)):
                self._unusable[f] = self._unusable.get(f, 0) + 1
        warming_up = self.judge.warming_up
        v = self.judge.push(state, wrist=palm)
        if warming_up and not self.judge.warming_up:  # the lead-in ended: the first cycle starts
            self.cycle_start = float(state.t)
            self._unusable = {"": 0}  # the lead-in's unusable states are no cycle's
            self.feedback.new_cycle()
            if self._reached is not None:
                self.next_target = (self._reached + 1) % self.path.n_targets
                self._reached = None
        return [] if v is None else [self._complete(v)]

    def _track_target(self, palm: np.ndarray) -> None:
        """Reaching: remember which target the hand went out to (beyond half the radius)."""
        rel = palm[:2] - self.path.centre[:2]
        if float(np.hypot(*rel)) > 0.5 * self.path.radius:
            self._reached = int(self.path.target_index(palm.reshape(1, 3))[0])

    def _complete(self, v: CycleVerdict) -> CycleResult:
        t_start, t_end, verdict = float(v.t_start), float(v.t_end), v.verdict
        t_out, frac, max_d = float(v.time_outside), float(v.fraction_outside), float(v.max_displacement)
        t = np.asarray(self._t)
        i0, i1 = np.searchsorted(t, [t_start, t_end])
        hand = np.asarray(self._hand[i0:i1]).reshape(-1, 3)
        if len(hand):
            mean_d, acc = scoring.path_accuracy(self.path.distance(hand), self.band)
            nj = scoring.normalized_jerk(t[i0:i1], hand)
            spa = scoring.trajectory_sparc(t[i0:i1], hand)
        else:
            mean_d, acc, nj, spa = math.nan, 0.0, math.nan, math.nan
        # over the moving time (reaching: s per reach): the idle stretches the verdict leaves
        # out are no pace either, a rest mid-lap does not make a proper lap slow
        pace = scoring.pace_score(moving_time(v), self.target_cycle_s)
        smooth = scoring.smoothness_score(spa, self.sparc_reference)
        proper = verdict != "compensatory"
        points = scoring.cycle_points(acc, pace, smooth, proper)
        if verdict == UNJUDGED:
            # the game could not see this cycle (tracker not usable for much of it):
            # neither judged nor scored; the record keeps the reason
            acc = pace = smooth = math.nan
            points = 0
        why = list(v.reasons)
        cause = unusable_cause(self._unusable) if verdict == UNJUDGED else None
        if cause is not None:
            why.append(cause)
        reason = reasons.render(why)  # English, stable in session.json; the codes beside it
        self._unusable = {"": 0}
        result = CycleResult(
            index=len(self.results) + 1, t_start=t_start, t_end=t_end, verdict=verdict, reason=reason,
            reason_codes=[r.to_dict() for r in why],
            time_outside_s=t_out, fraction_outside=frac, max_displacement_m=max_d, mean_path_distance_m=mean_d,
            accuracy=acc, pace=pace, normalized_jerk=nj, smoothness=smooth, points=points,
            longest_outside_s=v.longest_outside, idle_s=float(v.idle_s),
            sparc=None if not math.isfinite(spa) else spa)
        self.results.append(result)
        self._banner_until = self.t_now + BANNER_S
        self.cycle_start = t_end
        if self._reached is not None:
            self.next_target = (self._reached + 1) % self.path.n_targets
            self._reached = None
        self.feedback.new_cycle()
        # drop hand samples older than the finished cycle (keep the trail)
        keep = int(np.searchsorted(t, min(t_end, self.t_now - TRAIL_S)))
        del self._t[:keep], self._hand[:keep]
        return result

    def with_truth(self, result: CycleResult, truth_cycle) -> CycleResult:
        return replace(result, truth_label=truth_cycle.label, truth_fraction_outside=truth_cycle.fraction_outside,
                       truth_max_displacement_m=truth_cycle.max_displacement)


def default_judge(path: Path, settings: PatientSettings) -> CycleJudge:
    """The compensation judge of ``tracking.compensation`` for this path and settings (it
    follows the palm's progress along the path continuously, ``PathProgress``)."""
    return CycleJudge(settings.thresholds(), path)

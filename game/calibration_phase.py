"""Calibration before play: set the nominal shoulder, then wait until tracking converged.

Step 1, "hold": the patient sits upright and holds still for ``hold_s``. The nominal
shoulder position is the one the device measured at calibration when it reports one
(``SourceInfo.nominal_shoulder``: for the cable robot the therapist holds a rope end on
the acromion, Sec. 4.1 of Passon et al. 2020), else the median of the tracker's shoulder
estimates during the hold (trackers that see the shoulder, e.g. cameras).
Step 2, "move": the patient keeps moving along the path until the tracker reports OK
(the inertial tracker needs motion to find its heading); progress is the tracker's
``convergence`` (0..1).

After convergence the calibration is checked for plausibility (``check_plausible``)
before any cycle is judged against it: the estimated shoulder must lie within
``MAX_SHOULDER_MISMATCH_M`` of the nominal shoulder (a device reporting a shoulder
1.4 m away would make every cycle "compensatory"), and the elbow must move on the side of
the shoulder the device's arm side says (the upper arm hangs slightly abducted: the elbow
lies lateral of the shoulder, x > 0 for a right arm in R; a wrong ``arm_side`` mirrors
the path away from the hand and no cycle ever completes). On a mismatch ``step`` becomes
"implausible" and ``problem`` says why: the therapist recalibrates (checks the device's
set-up) instead of playing.

Calibration waits for tracking to converge up to ``MAX_CALIBRATION_S`` of tracking time
(hold and move; time without tracking not counted: lost states, as while a live device is
out or its streams are refused, and gaps between states, as while it is silent; a live
session waits through outages on its own bound): faulty
or missing samples while the patient moves (NaN, a stall, rope slack) delay the
convergence (80-90 s instead of 20-40 s in the chaos runs of seed 1), and a patient keeps
moving meanwhile, with the screen saying that tracking takes longer than usual. Past the
bound ``step`` becomes "expired": the session ends, calibration not completed.

Times in s, positions in m (robot frame).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tracking.state import LOST, OK, TrackingState

HOLD_S = 3.0
# s of tracking a calibration may take (hold and move) before the game gives up.
# Calm simulated sessions converge 13-37 s after the hold, under dense faults in calibration
# (NaN, stalls, slack for 10-40 s) after up to 90 s (chaos seed 1); 3 min is as long as a
# therapist lets a patient keep moving before checking the set-up
MAX_CALIBRATION_S = 180.0
# s of calibration after which the screen says that tracking takes longer than usual
LONGER_THAN_USUAL_S = 45.0
# s between two states beyond which the time between them is no tracking (a silent source)
TRACKING_GAP_S = 0.5
# the estimated shoulder after convergence against the nominal one, m: the simulated
# patients, compensating or leaning while they calibrate, stay within 0.22 m (S1, S3, S5
# (S3 both arms), all four levels, profiles proper / compensatory / static-lean, seed 1;
# docs/game.md); trunk compensation itself rarely exceeds 0.25 m
MAX_SHOULDER_MISMATCH_M = 0.35
# median lateral offset of the elbow from the shoulder (side sign times x, m) below which
# the arm is taken for the other one: the same simulated patients keep it at +0.02..+0.17 m
ARM_SIDE_MARGIN_M = -0.01
MIN_SIDE_SAMPLES = 25  # states with shoulder and elbow needed to judge the side


def side_mismatch(lateral_m: np.ndarray, arm_side: str) -> str | None:
    """Why the elbow's lateral offsets from the shoulder (elbow x - shoulder x, m in R, one
    per tracking state) contradict the arm side, or None when they agree or are too few."""
    if len(lateral_m) < MIN_SIDE_SAMPLES:
        return None
    sign = 1.0 if arm_side == "right" else -1.0
    med = float(np.median(lateral_m))
    if sign * med >= ARM_SIDE_MARGIN_M:
        return None
    seen = "left" if med < 0 else "right"
    return (f"the elbow moved {abs(100 * med):.0f} cm to the {seen} of the shoulder, as a {seen} arm does, "
            f"but the device says arm_side = {arm_side}")


def shoulder_mismatch(shoulder: np.ndarray | None, nominal: np.ndarray | None) -> str | None:
    """Why the tracker's converged shoulder (3,) m contradicts the nominal shoulder (3,) m,
    or None when they are within ``MAX_SHOULDER_MISMATCH_M`` (or either is unknown)."""
    if shoulder is None or nominal is None:
        return None
    d = float(np.linalg.norm(np.asarray(shoulder, float) - np.asarray(nominal, float)))
    if d <= MAX_SHOULDER_MISMATCH_M:
        return None
    return (f"the tracked shoulder is {100 * d:.0f} cm from the nominal shoulder "
            f"{[round(float(v), 3) for v in nominal]} m (at most {100 * MAX_SHOULDER_MISMATCH_M:.0f} cm expected)")


@dataclass
class Calibration:
    nominal_from_device: np.ndarray | None
    hold_s: float = HOLD_S
    arm_side: str = "right"  # the device's (SourceInfo.arm_side)
    step: str = "hold"  # "hold" -> "move" -> "done", "implausible" (``problem`` says why) or "expired"
    max_s: float = MAX_CALIBRATION_S
    problem: str | None = None
    t_start: float | None = None
    nominal: np.ndarray | None = None
    progress: float = 0.0
    t_move: float | None = None  # when step 2 ("move") began, s
    t_last: float | None = None
    untracked_s: float = 0.0  # s of the calibration without tracking (lost states, gaps between states)
    _samples: list = field(default_factory=list)
    _lateral: list = field(default_factory=list)  # elbow x - shoulder x, m, per state

    def update(self, state: TrackingState) -> None:
        if self.step in ("done", "implausible", "expired"):
            return
        if self.t_start is None:
            self.t_start = state.t
        if self.t_last is not None and (state.status == LOST or state.t - self.t_last > TRACKING_GAP_S):
            self.untracked_s += max(0.0, state.t - self.t_last)
        self.t_last = state.t
        if self.elapsed_s > self.max_s:
            self.step = "expired"
            return
        if state.shoulder is not None and state.elbow is not None and state.status != "lost":
            self._lateral.append(float(state.elbow[0] - state.shoulder[0]))
        if self.step == "hold":
            if state.shoulder is not None and state.status != "lost":
                self._samples.append(np.asarray(state.shoulder, dtype=float))
            self.progress = min(1.0, (state.t - self.t_start) / self.hold_s)
            if state.t - self.t_start >= self.hold_s:
                if self.nominal_from_device is not None:
                    self.nominal = np.asarray(self.nominal_from_device, dtype=float)
                elif self._samples:
                    self.nominal = np.median(np.asarray(self._samples), axis=0)
                if self.nominal is not None:
                    self.step = "move"
                    self.t_move = state.t
        if self.step == "move":
            self.progress = 1.0 if state.status == OK else float(np.clip(state.convergence, 0.0, 0.99))
            if state.status == OK:
                self.problem = self.check_plausible(state)
                self.step = "done" if self.problem is None else "implausible"

    def check_plausible(self, state: TrackingState) -> str | None:
        """Why the converged calibration cannot be trusted (shoulder far from the nominal
        one, the elbow on the other arm's side), or None."""
        problems = [p for p in (shoulder_mismatch(state.shoulder, self.nominal),
                                side_mismatch(np.asarray(self._lateral), self.arm_side)) if p]
        return "; ".join(problems) or None

    @property
    def elapsed_s(self) -> float:
        """Seconds of calibration with tracking so far (0 before the first state)."""
        return 0.0 if self.t_start is None else self.t_last - self.t_start - self.untracked_s

    @property
    def expired(self) -> bool:
        """Tracking did not converge within ``max_s``: the calibration gives up."""
        return self.step == "expired"

    @property
    def longer_than_usual(self) -> bool:
        return self.elapsed_s > LONGER_THAN_USUAL_S

    @property
    def moving_s(self) -> float:
        """Seconds spent in step 2 so far (0 before it)."""
        return 0.0 if self.t_move is None or self.t_last is None else self.t_last - self.t_move

    @property
    def done(self) -> bool:
        return self.step == "done"

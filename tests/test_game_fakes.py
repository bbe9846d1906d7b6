"""Fakes for the game's tests: a scripted source + tracker that publish TrackingStates
with a known shoulder displacement per cycle (no simulator, no estimator)."""
import numpy as np

from tracking.hal import ListSource, RobotSample, SourceInfo
from tracking.level import load_level
from tracking.state import CONVERGING, OK, TrackingState
from tracking.stream_guard import StreamGuard
from tracking.tracker_config import TrackerConfig

NOMINAL = np.array([0.05, -0.15, 0.92])
RATE = 25.0


def scripted(level_name="rectangle", displacements=(0.03, 0.15, 0.03), cycle_s=4.6, converge_s=2.0,
             outside_share=0.6):
    """(source, tracker, level, truth times) for cycles whose shoulder leaves the nominal
    position by ``displacements[k]`` for ``outside_share`` of cycle k (in its middle).

    The hand runs along the level's path (centred as ``game.exercise.session_path``
    places it for NOMINAL); tracking converges at phase 0.1 of the cycle before cycle 0, so
    on a closed path (11.6 cm past the rectangle's start) the judge's first boundary, the
    end of the lead-in, comes 0.9 cycles later. Reaching: phase 0.1 of a reach is 1 cm from
    home (minimum jerk), the hand is at the start and that first reach is a whole one."""
    from game.exercise import session_path

    level = load_level(level_name)
    path = session_path(level, NOMINAL, "right")
    t_play = converge_s + 0.9 * cycle_s
    n = len(displacements)
    t = np.arange(1, int((t_play + n * cycle_s + 0.5) * RATE)) / RATE
    phase = np.clip((t - t_play) / cycle_s, -0.95, None)
    hand = path.point_at(phase)
    disp = np.zeros((len(t), 3))
    k = np.floor(phase).astype(int)
    frac = phase - k
    for i, d in enumerate(displacements):
        m = (k == i) & (np.abs(frac - 0.5) < outside_share / 2)
        disp[m, 1] = d
    info = SourceInfo("end-effector", "right", {"robot": RATE}, name="scripted",
                      nominal_shoulder=tuple(NOMINAL))
    samples = [RobotSample(float(ti), h, h - [0, 0.05, 0], h - [0, 0.25, 0]) for ti, h in zip(t, hand)]
    tracker = ScriptedTracker(dict(zip(np.round(t, 4), NOMINAL + disp)), converge_s, StreamGuard(info, TrackerConfig()))
    return ListSource(info, samples), tracker, level, t_play


class ScriptedTracker:
    """Publishes the scripted shoulders; its guard (``Tracker.guard``) only paces the replay."""

    def __init__(self, shoulders: dict, converge_s: float, guard: StreamGuard):
        self.guard = guard
        self.shoulders = shoulders
        self.converge_s = converge_s
        self.state = None

    def push(self, s):
        ok = s.t >= self.converge_s
        self.state = TrackingState(t=s.t, shoulder=self.shoulders[round(s.t, 4)], elbow=None, hand=s.wrist_cuff,
                                   nominal_shoulder=NOMINAL, status=OK if ok else CONVERGING,
                                   convergence=min(1.0, s.t / self.converge_s))
        return self.state

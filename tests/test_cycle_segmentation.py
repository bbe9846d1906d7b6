"""Cycles that survive reversals, stops and idling (issue 15): what counts as a cycle and
what as an interruption (``tracking.compensation`` module docstring)."""
import numpy as np
import pytest

from tracking.compensation import (COMPENSATORY, LAP, PROPER, RESTART, UNJUDGED, CompensationThresholds, CycleJudge,
                                   LapCounter, idle_mask)
from tracking.paths import RectanglePath
from tracking.state import OK, TrackingState

NOM = np.array([0.0, -0.2, 1.0])
PATH = RectanglePath([0.0, 0.4, 0.8], 0.36, 0.22)


def _state(t, disp, flags=()):
    sh = NOM + np.array([disp, 0.0, 0.0])
    return TrackingState(t=t, shoulder=sh, elbow=sh, hand=None, nominal_shoulder=NOM, status=OK, flags=flags)


def _run(phase_of_t, t_end, disp_of_t=lambda t: 0.03, flags_of_t=lambda t: (), dt=0.04):
    """The judge over a scripted hand: phase (laps, any sign) and shoulder displacement (m) per time."""
    judge = CycleJudge(CompensationThresholds(), PATH, hand_offset=0.0)
    rng = np.random.default_rng(0)
    for t in np.arange(0.0, t_end, dt):
        p = PATH.point_at(np.array([phase_of_t(t)]))[0] + rng.normal(0, 0.002, 3)
        judge.push(_state(t, disp_of_t(t), flags_of_t(t)), p)
    return judge.verdicts


def test_ten_wrong_way_laps_need_not_be_paid_back_before_eight_proper_ones_count():
    T = 4.6
    turn = 10.3 * T

    def phase(t):  # backwards for 10.3 laps, then forwards
        return -t / T if t < turn else -10.3 + (t - turn) / T

    v = _run(phase, turn + 8.5 * T)
    # the part back to the path's start (0.3 lap) is no cycle, the eight laps after it are
    assert len(v) == 8 and all(x.verdict == PROPER for x in v)
    assert all(x.t_end - x.t_start == pytest.approx(T, abs=0.2) for x in v)


def test_a_hand_parked_at_the_start_for_a_minute_leaves_the_next_lap_one_proper_cycle():
    T = 4.6

    def phase(t):  # two laps, 60 s parked just past the start, two laps
        return t / T if t < 2 * T else 2.0 + 0.01 if t < 2 * T + 60 else 2.01 + (t - 2 * T - 60) / T

    # leaning back in the chair while resting: the shoulder is 'outside' but nothing moves
    rest = lambda t: 0.15 if 2 * T + 2 < t < 2 * T + 58 else 0.03
    v = _run(phase, 4 * T + 60.5, rest)
    assert [x.verdict for x in v] == [PROPER] * 4
    assert v[2].idle_s == pytest.approx(60.0, abs=4.0) and "idle left out" in v[2].reason
    assert v[2].fraction_outside == 0.0
    assert v[3].idle_s == 0.0


def test_a_stop_mid_lap_is_left_out_and_the_lap_still_counts():
    T = 4.6

    def phase(t):  # 1.5 laps, a 20-s stop, the rest
        return t / T if t < 1.5 * T else 1.5 if t < 1.5 * T + 20 else 1.5 + (t - 1.5 * T - 20) / T

    v = _run(phase, 3 * T + 20.5, lambda t: 0.15 if 1.5 * T + 1 < t < 1.5 * T + 19 else 0.03)
    assert [x.verdict for x in v] == [PROPER, PROPER, PROPER]
    assert v[1].idle_s == pytest.approx(20.0, abs=3.5)


def test_five_minutes_of_fidgeting_on_the_spot_make_no_cycle():
    T = 4.6

    def phase(t):  # a lap, 300 s of small movements back and forth (+-3 % of a lap), two laps
        if t < T:
            return t / T
        if t < T + 300:
            return 1.0 + 0.03 * np.sin(2 * np.pi * (t - T) / 2.4) ** 2
        return 1.0 + (t - T - 300) / T

    v = _run(phase, 3 * T + 300.5)
    assert len(v) == 3
    assert v[1].idle_s == pytest.approx(300.0, abs=5.0) and v[1].verdict == PROPER


def test_a_cycle_whose_heading_is_uncertain_is_unjudged_with_the_reason():
    T = 4.6
    v = _run(lambda t: t / T, 3 * T + 0.5, lambda t: 0.15,
             lambda t: ("heading_uncertain",) if T < t < 2 * T else ())
    assert [x.verdict for x in v] == [COMPENSATORY, UNJUDGED, COMPENSATORY]
    assert "shoulder estimate available" in v[1].reason


def test_lap_counter_events():
    lc = LapCounter()
    assert lc.push(0.0, 0.0) is None
    assert lc.push(5.0, 1.0) == LAP
    assert lc.push(6.0, 0.85) == RESTART  # back past the lap's start
    assert lc.push(7.0, 0.5) is None
    assert lc.push(9.0, 1.0) == RESTART  # only half a lap since the turn
    assert lc.push(14.0, 2.0) == LAP


def test_idle_mask_marks_stretches_without_forward_progress():
    t = np.arange(0.0, 20.0, 0.1)
    prog = np.where(t < 5, t / 5, np.where(t < 15, 1.0, 1.0 + (t - 15) / 5))
    m = idle_mask(t, prog, idle_s=3.0, idle_progress=0.03)
    assert not m[t < 4.8].any() and m[(t > 5.1) & (t < 14.8)].all() and not m[t > 15.2].any()
    assert not idle_mask(t, prog, idle_s=12.0, idle_progress=0.03).any()


def test_a_long_idle_cycle_does_not_switch_the_warning_off():
    """The allowed time outside is the session's one warning delay (the allowed share x the
    level's target cycle time, as the screen and the report say it): an idle 323-s cycle
    neither stretches it (it once set 'warning after 64.6 s') nor shortens it."""
    from game.exercise import Exercise, session_path
    from game.settings import PatientSettings
    from tracking.compensation import CycleVerdict
    from tracking.level import load_level

    class Judge:  # a lead-in, then a 323-s cycle with 320 s idle, then a 400-s one without
        spans = iter([(0.0, 2.0, 0.0), (2.0, 325.0, 320.0), (325.0, 725.0, 0.0)])

        def push(self, state, wrist=None):
            if state.t not in (2.0, 325.0, 725.0):
                return None
            a, b, idle = next(self.spans)
            return CycleVerdict(0, a, b, PROPER, 0.0, 0.0, 0.0, 0.03, 1.0, "", idle)

    level = load_level("rectangle")
    settings = PatientSettings()
    ex = Exercise(level, session_path(level, NOM, "right"), settings, judge=Judge())
    allowed = []
    for t in (0.0, 2.0, 325.0, 725.0):
        ex.update(_state(t, 0.03))
        allowed.append(ex.feedback.allowed_s)
    nominal = settings.fraction_outside * ex.target_cycle_s
    assert allowed == pytest.approx([nominal] * 4)

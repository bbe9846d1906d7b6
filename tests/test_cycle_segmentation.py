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
        ph = phase_of_t(t)
        p = PATH.point_at(np.array([ph]))[0] + rng.normal(0, 0.002, 3) if np.isfinite(ph) else None
        judge.push(_state(t, disp_of_t(t), flags_of_t(t)), p)  # (None: no hand seen, state.hand is None)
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


def test_the_lead_in_is_no_cycle_and_a_hand_parked_at_the_start_has_none():
    T = 4.6
    # play begins with the hand 0.4 laps along: the 0.6 lap to the first boundary is no cycle
    judge = CycleJudge(CompensationThresholds(), PATH, hand_offset=0.0)
    seen = []
    for t in np.arange(0.0, 2.6 * T, 0.04):
        judge.push(_state(t, 0.03), PATH.point_at(np.array([0.4 + t / T]))[0])
        seen.append((t, judge.warming_up))
    assert [round(v.t_start / T, 1) for v in judge.verdicts] == [0.6, 1.6]
    flips = [b[0] for a, b in zip(seen, seen[1:]) if a[1] != b[1]]
    assert seen[0][1] and len(flips) == 1 and 0.4 * T < flips[0] < 0.7 * T  # warming up until the boundary
    # parked at the start for 20 s, then two laps: two cycles, the first one with the wait left out
    v = _run(lambda t: 0.003 if t < 20 else 0.003 + (t - 20) / T, 20 + 2 * T + 0.3)
    assert len(v) == 2 and v[0].t_start == 0.0 and v[0].idle_s == pytest.approx(20.0, abs=3.5)
    lc = LapCounter()
    lc.push(0.0, 0.5)
    assert lc.lead_in and lc.push(3.0, 1.0) == RESTART and not lc.lead_in


def test_a_rest_mid_lap_with_an_outage_in_it_is_one_cycle_with_the_rest_left_out():
    """60 s parked half way round a lap, the robot's hand position lost for 2 s in the
    middle of it: still one cycle, the whole rest idle (an unknown progress between idle
    samples was once enough to switch the idle rule off for the whole cycle)."""
    T = 4.6

    def phase(t):  # 1.5 laps, 60 s parked (hand unseen 20-22 s into it), 1.5 laps
        if t < 1.5 * T:
            return t / T
        if t < 1.5 * T + 60:
            return np.nan if 20 < t - 1.5 * T < 22 else 1.5
        return 1.5 + (t - 1.5 * T - 60) / T

    v = _run(phase, 3 * T + 60.5, lambda t: 0.15 if 1.5 * T + 2 < t < 1.5 * T + 58 else 0.03)
    assert [x.verdict for x in v] == [PROPER] * 3
    assert v[1].t_end - v[1].t_start == pytest.approx(T + 60, abs=0.3)
    assert v[1].idle_s == pytest.approx(60.0, abs=1.0) and v[1].fraction_outside == 0.0


def test_an_idle_stretch_is_no_cycle():
    # parked at the start for two minutes: no cycle, the hand still at the start
    assert _run(lambda t: 0.003, 120.0) == []
    # a minute parked half way round, then the session ends: no cycle either
    assert _run(lambda t: 0.5, 60.0) == []
    judge = CycleJudge(CompensationThresholds(), PATH, hand_offset=0.0)
    for t in np.arange(0.0, 60.0, 0.04):
        judge.push(_state(t, 0.03), PATH.point_at(np.array([0.5]))[0])
    assert judge.warming_up and judge.verdicts == []  # begun half way round: still the lead-in
    assert judge.finish(60.0) is None  # (nor is it one at the end)


def test_a_reach_begun_at_home_is_cycle_1_one_begun_out_is_the_lead_in():
    from tracking.paths import ReachingPath

    path = ReachingPath([0.0, 0.4, 0.8], 0.13)
    T = 3.0
    for p0, first in ((0.11, 0.0), (0.3, 0.7 * T)):  # 1 cm from home; 9 cm out towards the target
        judge = CycleJudge(CompensationThresholds(time_outside=1.0), path, hand_offset=0.0)
        assert float(np.linalg.norm(path.point_at(np.array([p0]))[0] - path.point_at(np.zeros(1))[0])) == \
            pytest.approx(0.01 if p0 < 0.2 else 0.089, abs=0.003)
        for t in np.arange(0.0, 3.0 * T + 0.3, 0.02):
            judge.push(_state(t, 0.03), path.point_at(np.array([p0 + t / T]))[0])
        # (the hand is within 1 cm of home from phase 0.89 on: the most forward match, the next reach's start)
        assert judge.verdicts[0].t_start == pytest.approx(first, abs=0.5)
        assert len(judge.verdicts) == (3 if p0 < 0.2 else 2)


def _uniform(path, phase):
    """The point at ``phase`` (laps) of a hand going round the rectangle's corners at a
    constant speed (the path's own timing stops at every corner)."""
    c = path.corners()
    edges = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
    s = (phase % 1.0) * edges.sum()
    k = min(int(np.searchsorted(np.cumsum(edges), s, side="right")), 3)
    u = (s - np.concatenate([[0.0], np.cumsum(edges)])[k]) / edges[k]
    return c[k] + u * (c[(k + 1) % 4] - c[k])


def _hand_state(t, point, disp=0.03):
    sh = NOM + np.array([disp, 0.0, 0.0])
    return TrackingState(t=t, shoulder=sh, elbow=None, hand=point, nominal_shoulder=NOM, status=OK)


def test_pace_and_the_cycle_time_count_the_moving_time_only():
    """The game with its judge: a hand parked at the start for 20 s, then three laps at the
    level's pace, the second with a 60-s rest half way; then a lap at half the pace without
    a stop, all at a constant speed. The waits are no pace (pace ~1, idle_s the wait); the
    slow lap is (pace 0: twice the target time)."""
    from game.exercise import Exercise, moving_time, session_path
    from game.settings import PatientSettings
    from tracking.level import load_level

    level = load_level("rectangle")
    path = session_path(level, NOM, "right")
    ex = Exercise(level, path, PatientSettings(cuff_to_palm_m=0.0))
    T = ex.target_cycle_s
    slow = 2.0 * T

    def phase(t):
        if t < 20:
            return 0.0
        u = t - 20
        if u < 1.5 * T:
            return u / T
        if u < 1.5 * T + 60:
            return 1.5
        u -= 60
        return u / T if u < 3 * T else 3 + (u - 3 * T) / slow

    results, warm = [], []
    for t in np.arange(0.0, 20 + 3 * T + 60 + slow + 0.3, 0.04):
        results += ex.update(_hand_state(t, _uniform(path, phase(t))))
        warm.append(ex.warming_up)
    assert not any(warm)  # parked at the start: no lead-in, the first lap is cycle 1
    assert [r.index for r in results] == [1, 2, 3, 4] and all(r.verdict == PROPER for r in results)
    assert [round(r.idle_s) for r in results[:3]] == [pytest.approx(20, abs=1), pytest.approx(60, abs=1), 0]
    assert all(r.pace > 0.9 for r in results[:3]) and results[3].pace < 0.05 and results[3].idle_s == 0.0
    assert results[1].t_end - results[1].t_start == pytest.approx(T + 60, abs=0.3)  # the record keeps the span
    from tracking.compensation import CycleVerdict
    v = CycleVerdict(0, 10.0, 80.0, PROPER, 0.0, 0.0, 0.0, 0.03, 1.0, "", 60.0)
    assert moving_time(v) == pytest.approx(10.0)


def test_idle_mask_marks_stretches_without_forward_progress():
    t = np.arange(0.0, 20.0, 0.1)
    prog = np.where(t < 5, t / 5, np.where(t < 15, 1.0, 1.0 + (t - 15) / 5))
    m = idle_mask(t, prog, idle_s=3.0, idle_progress=0.03)
    assert not m[t < 4.8].any() and m[(t > 5.1) & (t < 14.8)].all() and not m[t > 15.2].any()
    assert not idle_mask(t, prog, idle_s=12.0, idle_progress=0.03).any()
    # unknown progress (no hand seen) inside the stop is idle, in the motion it is not
    gaps = prog.copy()
    gaps[(t > 9.0) & (t < 10.0)] = np.nan
    gaps[(t > 2.0) & (t < 2.5)] = np.nan
    g = idle_mask(t, gaps, idle_s=3.0, idle_progress=0.03)
    assert np.array_equal(g[~np.isnan(gaps)], m[~np.isnan(gaps)])
    assert g[(t > 9.0) & (t < 10.0)].all() and not g[(t > 2.0) & (t < 2.5)].any()
    # an outage (no estimate either) longer than 0.5 s inside the stop is no idle, and the
    # stop's sides are idle only where they are 3 s long on their own; 0.4 s of it is idle
    for lo, hi, idle in ((9.0, 10.0, False), (9.0, 9.4, True)):
        out = prog.copy()
        gap = (t > lo) & (t < hi)
        out[gap] = np.nan
        o = idle_mask(t, out, idle_s=3.0, idle_progress=0.03, seen=~gap)
        assert o[gap].all() == idle and o[gap].any() == idle
        assert o[(t > 5.1) & (t < 5.8)].all()  # 5.1-9.0: longer than 3 s on its own
    out = prog.copy()
    gap = (t > 6.5) & (t < 13.0)
    out[gap] = np.nan
    o = idle_mask(t, out, idle_s=3.0, idle_progress=0.03, seen=~gap)
    assert not o[(t > 5.1) & (t < 13.0)].any()  # 1.5 s and 2 s either side: too short on their own


def test_a_long_idle_cycle_does_not_switch_the_warning_off():
    """The allowed time outside is the session's one warning delay (the allowed share x the
    level's target cycle time, as the screen and the report say it): an idle 323-s cycle
    neither stretches it (it once set 'warning after 64.6 s') nor shortens it."""
    from game.exercise import Exercise, session_path
    from game.settings import PatientSettings
    from tracking.compensation import CycleVerdict
    from tracking.level import load_level

    class Judge:  # no lead-in, a 2-s cycle, a 323-s cycle with 320 s idle, then a 400-s one without
        spans = iter([(0.0, 2.0, 0.0), (2.0, 325.0, 320.0), (325.0, 725.0, 0.0)])
        warming_up = False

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


@pytest.mark.parametrize("first", [1, 2, 5])
def test_reaches_to_targets_in_another_order_than_the_path_s_are_one_cycle_each(first):
    """Judging begun at the patient's reach to target ``first`` (after calibration the
    patient is at any reach; or a target skipped): the segmenter matched each reach on the
    path's own next spoke, lagged by up to half a reach, caught up with a jump at the target
    and cut a cycle there (chaos seed 2 run 182: a 1.0-s cycle inside a reach; here 2
    reaches away a 17-s one). Every reach, out and back, is one cycle of its 3 s, ending at
    home."""
    from tracking.paths import ReachingPath

    path = ReachingPath([0.0, 0.4, 0.8], 0.13)
    T = 3.0
    judge = CycleJudge(CompensationThresholds(), path, hand_offset=0.0)
    rng = np.random.default_rng(first)
    for t in np.arange(0.0, 8 * T + 0.3, 0.04):
        judge.push(_state(t, 0.03), path.point_at(np.array([first + t / T]))[0] + rng.normal(0, 0.002, 3))
    v = judge.verdicts
    assert len(v) == 8
    assert all(2.9 <= c.t_end - c.t_start <= 3.1 for c in v[1:])  # (the first ends as the hand nears home)
    home = path.point_at(np.zeros(1))[0][:2]
    ends = [path.point_at(np.array([first + c.t_end / T]))[0][:2] for c in v]
    assert max(float(np.hypot(*(e - home))) for e in ends) < 0.03  # (the targets are 13 cm out)

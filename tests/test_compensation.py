"""Cycle segmentation from measured progress and the proper/compensatory rule."""
import math

import numpy as np
import pytest

from tracking.compensation import (COMPENSATORY, PROPER, UNJUDGED, CompensationThresholds, CycleJudge, CycleSegmenter,
                                   judge_cycle, longest_run, possible_longest_run)
from tracking.state import CONVERGING, OK, TrackingState

NOM = np.array([0.0, -0.2, 1.0])


def _disp(t, outside_windows, inside=0.04, outside=0.14):
    d = np.full(len(t), inside)
    for a, b in outside_windows:
        d[(t >= a) & (t < b)] = outside
    return d


@pytest.mark.parametrize("fraction,expected", [(0.19, PROPER), (0.21, COMPENSATORY)])
def test_a_cycle_just_under_and_just_over_the_20_percent_line(fraction, expected):
    t = np.arange(0, 5.0, 0.04)  # 125 samples of 40 ms
    d = _disp(t, [(1.0, 1.0 + 5.0 * fraction)])
    v = judge_cycle(t, d, CompensationThresholds(), cyclic=True, t_start=0.0, t_end=5.0)
    assert v.verdict == expected
    assert v.fraction_outside == pytest.approx(fraction, abs=0.01)
    assert v.max_displacement == pytest.approx(0.14)
    assert "20%" in v.reason


def test_the_time_rule_for_non_cyclic_exercises():
    t = np.arange(0, 6.0, 0.04)
    th = CompensationThresholds(time_outside=1.0)
    # three short excursions of 0.8 s (40 % of the time outside in total, never 1 s at a stretch)
    d = _disp(t, [(0.4, 1.2), (2.0, 2.8), (4.0, 4.8)])
    v = judge_cycle(t, d, th, cyclic=False)
    assert v.verdict == PROPER and v.longest_outside == pytest.approx(0.8, abs=0.05)
    assert v.time_outside == pytest.approx(2.4, abs=0.1)
    d = _disp(t, [(2.0, 3.2)])
    v = judge_cycle(t, d, th, cyclic=False)
    assert v.verdict == COMPENSATORY and v.longest_outside == pytest.approx(1.2, abs=0.05)
    # the same excursions judged as a cycle: 40 % > 20 %
    assert judge_cycle(t, _disp(t, [(0.4, 1.2), (2.0, 2.8), (4.0, 4.8)]), th).verdict == COMPENSATORY


def test_a_reach_shorter_than_the_allowed_time_with_time_outside_is_unjudged():
    """Chaos run 182: a 1.0-s reach wholly inside a lean of many seconds was judged proper,
    since no stretch in it could be longer than the allowed 1.0 s."""
    th = CompensationThresholds(time_outside=1.0)
    t = np.arange(3.0, 3.8, 0.04)  # a 0.8-s cycle
    v = judge_cycle(t, _disp(t, [(3.0, 3.8)]), th, cyclic=False, t_start=3.0, t_end=3.8)
    assert v.verdict == UNJUDGED and "too short" in v.reason and "0.8 s" in v.reason
    assert judge_cycle(t, _disp(t, [(3.4, 3.6)]), th, cyclic=False, t_start=3.0, t_end=3.8).verdict == UNJUDGED
    # never outside: proper however short; as long as allowed and longer: the rule as before
    assert judge_cycle(t, _disp(t, []), th, cyclic=False, t_start=3.0, t_end=3.8).verdict == PROPER
    t = np.arange(3.0, 4.6, 0.04)
    assert judge_cycle(t, _disp(t, [(3.0, 3.6)]), th, cyclic=False, t_start=3.0, t_end=4.6).verdict == PROPER


def test_missing_estimates_do_not_count_and_too_few_give_unjudged():
    t = np.arange(0, 5.0, 0.04)
    d = _disp(t, [(0.0, 1.5)])
    d[t > 2.5] = np.nan  # half the cycle without estimates: 1.5 s of 2.5 s outside
    v = judge_cycle(t, d, CompensationThresholds(), t_start=0.0, t_end=5.0)
    assert v.usable_fraction == pytest.approx(0.5, abs=0.02)
    assert v.fraction_outside == pytest.approx(0.6, abs=0.02)
    d[t > 2.0] = np.nan
    assert judge_cycle(t, d, CompensationThresholds(), t_start=0.0, t_end=5.0).verdict == UNJUDGED


def test_a_stretch_outside_cut_by_a_loss_of_the_estimate_is_not_judged_proper():
    """Chaos seed 2 run 13 (reaching): the shoulder was outside from the cycle's start, rope
    slack took the estimate 1.0 s later; before, the cycle was judged proper ("1.0 s at a
    stretch, not longer than the allowed 1.0 s") while the truth was compensatory."""
    t = np.arange(0, 3.0, 0.04)
    th = CompensationThresholds(time_outside=1.0)
    d = _disp(t, [(0.0, 3.0)])
    d[t >= 0.96] = np.nan  # 0.96 s seen outside, then no estimate: may have gone on
    d[t >= 1.5] = 0.04  # (the estimate back, inside)
    v = judge_cycle(t, d, th, cyclic=False)
    assert v.usable_fraction > 0.5 and v.longest_outside == pytest.approx(0.96, abs=0.01)
    assert v.verdict == UNJUDGED and v.reason.startswith("shoulder beyond 10 cm for 1.0 s at a stretch, then no "
                                                         "estimate for 0.6 s: the stretch may have been longer")
    d[(t >= 0.96) & (t < 1.5)] = 0.04  # seen inside instead: proper
    assert judge_cycle(t, d, th, cyclic=False).verdict == PROPER
    d = _disp(t, [(0.0, 0.4)])
    d[(t >= 0.4) & (t < 0.8)] = np.nan  # a short loss after a short stretch: 0.8 s at most, proper
    assert judge_cycle(t, d, th, cyclic=False).verdict == PROPER
    out = np.array([0, 1, 0, 0, 0, 1, 0], dtype=bool)
    unknown = np.array([0, 0, 1, 1, 0, 0, 1], dtype=bool)
    assert possible_longest_run(out, unknown, np.full(7, 0.5)) == pytest.approx(1.5)  # 1 + 2, 3: one run
    assert possible_longest_run(np.zeros(7, bool), unknown, np.full(7, 0.5)) == 0.0


def test_longest_run():
    m = np.array([0, 1, 1, 0, 1, 1, 1, 0], dtype=bool)
    assert longest_run(m, np.full(8, 0.5)) == pytest.approx(1.5)
    assert longest_run(np.zeros(3, dtype=bool), np.ones(3)) == 0.0


def test_thresholds_validate():
    with pytest.raises(ValueError, match="radius"):
        CompensationThresholds(radius=-0.1)
    with pytest.raises(ValueError, match="fraction_outside"):
        CompensationThresholds(fraction_outside=1.5)
    with pytest.raises(ValueError, match="min_usable"):
        CompensationThresholds(min_usable=True)  # a flag is not a fraction


def test_segmenter_counts_each_cycle_once_despite_noise():
    t = np.arange(0, 30, 0.04)
    phase = (t / 5.0 + 0.01 * np.sin(40 * t)) % 1.0  # 6 cycles with jitter at every boundary
    seg = CycleSegmenter(cyclic=True)
    ends = [tt for tt, p in zip(t, phase) if seg.push(tt, p)]
    assert len(ends) == 5
    assert np.allclose(ends, [5, 10, 15, 20, 25], atol=0.1)
    # starting just before the start point (phase 0.98) does not end a cycle at once
    seg = CycleSegmenter(cyclic=True)
    ends = [tt for tt, p in zip(t, (phase - 0.02) % 1.0) if seg.push(tt, p)]
    assert len(ends) == 5 and ends[0] > 4.0


def test_segmenter_for_reaching():
    t = np.arange(0, 11, 0.04)
    phase = 0.5 * np.abs(np.sin(np.pi * t / 3.0))  # out (0.5) and back (0) every 3 s
    seg = CycleSegmenter(cyclic=False)
    ends = [tt for tt, p in zip(t, phase) if seg.push(tt, p)]
    assert len(ends) == 3


class _CirclePath:
    cyclic = True

    def progress(self, pts):
        return (np.arctan2(pts[:, 1], pts[:, 0]) / (2 * np.pi)) % 1.0


def _state(t, disp, status=OK):
    sh = NOM + np.array([disp, 0.0, 0.0])
    return TrackingState(t=t, shoulder=sh, elbow=sh, hand=None, nominal_shoulder=NOM, status=status)


def test_cycle_judge_online_with_states_and_wrist_positions():
    judge = CycleJudge(CompensationThresholds(), _CirclePath())
    out = []
    for k, t in enumerate(np.arange(0, 20.2, 0.04)):
        phase = t / 5.0
        wrist = np.array([math.cos(2 * np.pi * phase), math.sin(2 * np.pi * phase), 0.8])
        cycle = int(phase)
        # cycle 0 and 2 proper (2 cm), cycle 1 compensatory for 50 % of the time, cycle 3 15 %
        frac = {0: 0.0, 1: 0.5, 2: 0.0, 3: 0.15}.get(cycle, 0.0)
        disp = 0.13 if (phase - cycle) < frac else 0.02
        v = judge.push(_state(t, disp), wrist)
        if v is not None:
            out.append(v)
    assert [v.verdict for v in out] == [PROPER, COMPENSATORY, PROPER, PROPER]
    assert out[1].fraction_outside == pytest.approx(0.5, abs=0.02)
    assert out[1].t_start == pytest.approx(5.0, abs=0.05) and out[1].t_end == pytest.approx(10.0, abs=0.05)
    assert judge.verdicts == out


def test_cycle_judge_converging_states_and_the_time_outside_indicator():
    judge = CycleJudge(None, _CirclePath(), accept_converging=False)
    for t in np.arange(0, 5.2, 0.04):
        ph = t / 5.0
        judge.push(_state(t, 0.2, status=CONVERGING), np.array([math.cos(2 * np.pi * ph), math.sin(2 * np.pi * ph), 0]))
    assert judge.verdicts and judge.verdicts[0].verdict == UNJUDGED
    judge = CycleJudge(None, _CirclePath())
    for t in np.arange(0, 1.5, 0.04):
        judge.push(_state(t, 0.2), np.array([1.0, 0.0, 0.0]))
    assert judge.time_outside_now == pytest.approx(1.48, abs=0.05)
    with pytest.raises(ValueError, match="progress"):
        CycleJudge()


@pytest.mark.parametrize("kind", ["figure8", "reaching", "rectangle"])
def test_path_progress_follows_crossings_and_out_and_back_strokes(kind):
    from tracking.compensation import PathProgress
    from tracking.paths import FigureEightPath, ReachingPath, RectanglePath

    centre = [0.0, 0.4, 0.8]
    path = {"figure8": lambda: FigureEightPath(centre, 0.36, 0.2), "reaching": lambda: ReachingPath(centre, 0.13, 8),
            "rectangle": lambda: RectanglePath(centre, 0.36, 0.22)}[kind]()
    rng = np.random.default_rng(0)
    t = np.arange(0, 40.0, 0.04)
    phase = t / 4.0  # ten cycles
    pts = path.point_at(phase) + rng.normal(0, 0.005, (len(t), 3))
    follow = PathProgress(path)
    cum = np.array([follow(p) for p in pts])
    # geometry cannot time the slow ends of strokes finely (rectangle corners, reaching home/target)
    assert np.max(np.abs(cum - phase)[t > 0.5]) < (0.4 if kind == "reaching" else 0.15)
    # the judge ends each of the ten cycles (the last one only if noise carries it past 40 s)
    judge = CycleJudge(None, path, hand_offset=0.0)
    ends = [v.t_end for k, p in enumerate(pts) if (v := judge.push(_state(t[k], 0.02), p)) is not None]
    assert len(ends) in (9, 10) and np.allclose(ends[:9], 4.0 * np.arange(1, 10),
                                                  atol=0.7 if kind == "reaching" else 0.4)  # home within 1 cm


# -- the estimate's uncertainty: a verdict it could turn is not given ---------------------------

def _hover(t, level, share, inside=0.04):
    """Displacement (m): ``level`` for the first ``share`` of the cycle, ``inside`` after."""
    return np.where(t < t[0] + share * (t[-1] - t[0] + (t[1] - t[0])), level, inside)


@pytest.mark.parametrize("level,expected", [(0.115, COMPENSATORY), (0.105, UNJUDGED), (0.095, UNJUDGED),
                                            (0.085, PROPER)])
def test_a_shoulder_hovering_within_the_uncertainty_of_the_tolerance_is_not_judged(level, expected):
    """Half a cycle at ``level``: beyond 10 cm +- 1 cm the verdict holds for any error of the
    estimate within 1 cm; within it, the plain rule's verdict would be the error's."""
    t = np.arange(0, 5.0, 0.04)
    th = CompensationThresholds(uncertainty=0.01)
    v = judge_cycle(t, _hover(t, level, 0.5), th, t_start=0.0, t_end=5.0)
    assert v.verdict == expected
    assert v.fraction_outside == pytest.approx(0.5 if level > 0.10 else 0.0, abs=0.01)  # at the radius itself
    if expected == UNJUDGED:
        assert v.reasons[0].code == "near_tolerance_share"
        low, high = (0, 50) if level > 0.10 else (0, 50)
        assert v.reason.startswith(f"shoulder beyond 10 cm for {50 if level > 0.10 else 0}% of the cycle, "
                                   f"{low}-{high}% within the estimate's uncertainty of 1.0 cm (allowed 20%)")
    plain = judge_cycle(t, _hover(t, level, 0.5), CompensationThresholds(uncertainty=0.0), t_start=0.0, t_end=5.0)
    assert plain.verdict == (COMPENSATORY if level > 0.10 else PROPER)  # uncertainty 0: the paper's rule as it is


@pytest.mark.parametrize("level,expected", [(0.115, COMPENSATORY), (0.105, UNJUDGED), (0.095, UNJUDGED),
                                            (0.085, PROPER)])
def test_the_reaching_rule_leaves_a_stretch_near_the_tolerance_unjudged(level, expected):
    t = np.arange(0, 4.0, 0.04)
    th = CompensationThresholds(time_outside=1.0, uncertainty=0.01)
    d = np.where((t >= 1.0) & (t < 2.5), level, 0.04)  # 1.5 s at a stretch at ``level``
    v = judge_cycle(t, d, th, cyclic=False)
    assert v.verdict == expected
    if expected == UNJUDGED:
        assert v.reasons[0].code == "near_tolerance_stretch"
        assert "0.0-1.5 s within the estimate's uncertainty of 1.0 cm (allowed 1.0 s)" in v.reason


def test_a_given_verdict_holds_for_every_shoulder_error_within_the_uncertainty():
    """The guarantee, on random shoulder paths near the tolerance: the estimate is the true
    shoulder plus a constant error of norm <= u (any direction; the nominal shoulder with
    another), so the estimated displacement is within u of the true one (triangle
    inequality); whenever the judge gives a verdict, the paper's plain rule on the true
    shoulder gives the same, and with u = 0 the judge is the plain rule on the estimate."""
    rng = np.random.default_rng(7)
    u = 0.01
    t = np.arange(0, 5.0, 0.04)
    th, plain = CompensationThresholds(uncertainty=u), CompensationThresholds(uncertainty=0.0)
    judged = unjudged = 0
    for _ in range(300):
        nominal = np.array([0.2, -0.2, 1.0])
        # a lean of 7-13 cm forward with a ramp, a little sway: often within 1 cm of 10 cm
        lean = rng.uniform(0.07, 0.13) * np.clip(np.sin(np.pi * t / 5.0) * rng.uniform(1.0, 3.0), 0, 1)
        true = nominal + np.stack([0.01 * np.sin(t * rng.uniform(0.5, 3)), lean, 0.005 * np.cos(t)], axis=-1)
        e_sh, e_nom = (x / np.linalg.norm(x) * rng.uniform(0, u / 2) for x in rng.normal(size=(2, 3)))
        d_est = np.linalg.norm(true + e_sh - (nominal + e_nom), axis=1)
        d_true = np.linalg.norm(true - nominal, axis=1)
        assert np.all(np.abs(d_est - d_true) <= u + 1e-12)
        for cyclic in (True, False):
            v = judge_cycle(t, d_est, th, cyclic=cyclic, t_start=0.0, t_end=5.0)
            truth = judge_cycle(t, d_true, plain, cyclic=cyclic, t_start=0.0, t_end=5.0).verdict
            if v.verdict == UNJUDGED:
                unjudged += 1
            else:
                judged += 1
                assert v.verdict == truth
            assert judge_cycle(t, d_est, plain, cyclic=cyclic).verdict in (PROPER, COMPENSATORY)
    assert judged > 300 and unjudged > 30  # the paths do test both sides


def test_the_uncertainty_is_checked():
    with pytest.raises(ValueError, match="CompensationThresholds.uncertainty"):
        CompensationThresholds(uncertainty=-0.01)
    assert CompensationThresholds().uncertainty == 0.01

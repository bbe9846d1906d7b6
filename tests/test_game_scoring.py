"""Scores against analytic cases: normalised jerk of a minimum-jerk stroke, pace, path
accuracy, points; difficulty adaptation."""
import math

import numpy as np
import pytest

from game import difficulty as diff
from game import scoring


def min_jerk_stroke(T: float, L: float, rate: float = 100.0):
    t = np.arange(0.0, T + 1e-9, 1.0 / rate)
    tau = t / T
    x = L * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    return t, np.column_stack([x, 0.5 * x, np.zeros_like(x)])


@pytest.mark.parametrize("T,L", [(1.5, 0.2), (3.0, 0.45), (2.0, 0.05)])
def test_normalized_jerk_of_minimum_jerk_stroke_is_sqrt_360(T, L):
    t, pos = min_jerk_stroke(T, L)
    assert scoring.normalized_jerk(t, pos) == pytest.approx(math.sqrt(360.0), rel=2e-3)


def test_normalized_jerk_grows_with_tremor():
    t, pos = min_jerk_stroke(2.0, 0.3)
    shaky = pos + 0.004 * np.sin(2 * np.pi * 4.0 * t)[:, None]
    assert scoring.normalized_jerk(t, shaky) > 3 * scoring.normalized_jerk(t, pos)
    assert math.isnan(scoring.normalized_jerk(t[:10], pos[:10]))


def test_pace_score():
    assert scoring.pace_score(4.6, 4.6) == 1.0
    assert scoring.pace_score(9.2, 4.6) == 0.0
    assert scoring.pace_score(2.3, 4.6) == 0.0
    assert scoring.pace_score(4.6 * math.sqrt(2), 4.6) == pytest.approx(0.5)
    assert scoring.pace_score(0.0, 4.6) == 0.0


def test_path_accuracy():
    mean, score = scoring.path_accuracy(np.array([0.01, 0.02, 0.06, np.nan]), 0.05)
    assert mean == pytest.approx(0.03) and score == pytest.approx(1 - 0.03 / 0.05)
    assert scoring.path_accuracy(np.zeros(5), 0.05) == (0.0, 1.0)
    assert scoring.path_accuracy(np.full(5, 0.07), 0.05)[1] == 0.0  # beyond the band: none
    # graded: nearer the path scores higher, where "within the band" said 100 % for both
    assert scoring.path_accuracy(np.full(5, 0.01), 0.05)[1] > scoring.path_accuracy(np.full(5, 0.03), 0.05)[1]
    assert scoring.path_accuracy(np.array([np.nan]), 0.05)[1] == 0.0


def test_cycle_points_and_smoothness():
    assert scoring.cycle_points(1, 1, 1, True) == 100
    assert scoring.cycle_points(1, 1, 1, False) == 0  # a compensatory cycle earns no points
    assert scoring.cycle_points(0.5, 0, 0, True) == 25
    assert scoring.smoothness_score(-4.0, -2.0) == 0.5
    assert scoring.smoothness_score(-1.5, -2.0) == 1.0
    assert scoring.smoothness_score(math.nan, -2.0) == 0.0


def gaussian_sparc(a: float = math.log(1.0 / scoring.SPARC_AMP_TH)) -> float:
    """SPARC of a Gaussian speed profile, analytically: its spectrum exp(-2 pi^2 s^2 f^2)
    falls to the threshold at f_c, so in normalised frequency w = f/f_c it is exp(-a w^2),
    a = ln(1/threshold); SPARC = -int_0^1 sqrt(1 + (2 a w exp(-a w^2))^2) dw."""
    from scipy.integrate import quad

    return -quad(lambda w: math.sqrt(1.0 + (2 * a * w * math.exp(-a * w * w)) ** 2), 0.0, 1.0)[0]


def test_sparc_of_gaussian_speed_profile_matches_the_analytic_arc_length():
    rate = 50.0
    t = np.arange(0.0, 8.0, 1.0 / rate)
    speed = np.exp(-0.5 * ((t - 4.0) / 0.25) ** 2)  # f_c = 1.57 Hz, well below 10 Hz
    assert scoring.sparc(speed, rate) == pytest.approx(gaussian_sparc(), abs=0.01)
    assert math.isnan(scoring.sparc(np.zeros(100), rate))


def circle(t, T, phase_of_t, r=0.12):
    ph = phase_of_t(t / T)
    return np.column_stack([r * np.cos(2 * np.pi * ph), r * np.sin(2 * np.pi * ph), np.zeros_like(t)])


def test_trajectory_sparc_ignores_sensor_noise_but_sees_stop_and_go():
    """Constant-speed circle = the level's ideal: score 1, also with 3-mm white noise on
    every sample (the cuffs' noise that made the normalised jerk useless); stopping four
    times per cycle lowers the score clearly."""
    T = 5.0
    t = np.arange(0.0, T, 0.02)
    ideal = circle(t, T, lambda p: p)
    ref = scoring.trajectory_sparc(t, ideal)
    noisy = ideal + np.random.default_rng(1).normal(0.0, 0.003, ideal.shape)
    stop_go = circle(t, T, lambda p: p - np.sin(8 * np.pi * p) / (8 * np.pi))  # speed 0 four times
    assert scoring.smoothness_score(scoring.trajectory_sparc(t, noisy), ref) > 0.97
    assert scoring.normalized_jerk(t, noisy) > 5 * scoring.normalized_jerk(t, ideal)  # what went wrong before
    assert scoring.smoothness_score(scoring.trajectory_sparc(t, stop_go), ref) < 0.85
    assert math.isnan(scoring.trajectory_sparc(t[:20], ideal[:20]))


def test_difficulty_adaptation_and_override():
    good = [{"verdict": "proper", "accuracy": 0.9}] * 9 + [{"verdict": "compensatory", "accuracy": 0.9}]
    bad = [{"verdict": "compensatory", "accuracy": 0.9}] * 6 + [{"verdict": "proper", "accuracy": 0.9}] * 4
    assert diff.success_rate(good) == 0.9
    assert diff.next_difficulty(5, diff.success_rate(good), False) == 6
    assert diff.next_difficulty(5, diff.success_rate(bad), False) == 4
    assert diff.next_difficulty(5, 0.6, False) == 5
    assert diff.next_difficulty(5, 0.9, True) == 5  # therapist override
    assert diff.next_difficulty(10, 1.0, False) == 10 and diff.next_difficulty(1, 0.0, False) == 1
    assert diff.success_rate([]) is None
    assert diff.pace_factor(5) == 1.0 and diff.band_factor(5) == 1.0
    assert diff.pace_factor(10) < 1.0 < diff.pace_factor(1)

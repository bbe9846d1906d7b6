"""Heading-offset estimation (Eq. 3-8 and the window logic of section 3.2.2) on synthetic data."""
import json
import math

import numpy as np
import pytest

from tracking.inertial.heading import (DEFAULT, PUBLISHED, Detrend, HeadingEstimator, HeadingParams, Solver, Verdict,
                                       closed_form_delta, cost, cost_coefficients, cost_direct, one_step, optdelta,
                                       two_step)
from tracking.inertial.motion import enclosing_radius, leaves_sphere, moving_subwindows

DEG = math.pi / 180


def _rz(d):
    c, s = math.cos(d), math.sin(d)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _accelerations(n=500, seed=0):
    """Smooth horizontal joint accelerations (R frame) and elbow positions at 25 Hz."""
    t = np.arange(n) / 25.0
    w = 2 * np.pi / 5.0
    pos = np.column_stack([0.12 * np.cos(w * t), 0.08 * np.sin(w * t), 0.9 + 0.01 * np.sin(2 * w * t)])
    acc = np.column_stack([-0.12 * w * w * np.cos(w * t), -0.08 * w * w * np.sin(w * t),
                           -0.04 * w * w * np.sin(2 * w * t)])
    return t, pos, acc


def test_cost_sums_equal_the_literal_eq3_eq4():
    rng = np.random.default_rng(0)
    a, p = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    coeffs = cost_coefficients(a, p)
    for d in np.radians([0.0, 17.0, 137.0, 250.0, 359.0]):
        assert cost(d, coeffs) == pytest.approx(cost_direct(d, a, p), rel=1e-10)


@pytest.mark.parametrize("true_deg", [0.0, 37.3, 137.0, 212.6, 359.2])
def test_known_offset_is_recovered_to_the_grid_resolution(true_deg):
    t, _, p_R = _accelerations()
    a_I = p_R @ _rz(-true_deg * DEG).T  # the IMU sees the acceleration in a frame rotated by -delta
    a_I = a_I + np.random.default_rng(1).normal(0, 0.01, a_I.shape)
    coeffs = cost_coefficients(a_I, p_R)
    est = two_step(coeffs, 5 * DEG, 5 * DEG, 1 * DEG)  # Eq. 6-7
    err = (est / DEG - true_deg + 180) % 360 - 180
    assert abs(err) <= 0.5 + 1e-9  # the nearest degree
    assert abs(est / DEG - round(est / DEG)) < 1e-9  # a grid value
    exact = closed_form_delta(coeffs)
    assert abs((exact / DEG - true_deg + 180) % 360 - 180) < 0.2
    # Eq. 8 around a nearby previous estimate, and Eq. 5 on an explicit grid
    assert abs(one_step(coeffs, est + 3 * DEG, 5 * DEG, 1 * DEG) - est) < 1e-9
    grid = np.radians(np.arange(0, 360, 1.0))
    assert optdelta(grid, coeffs) == pytest.approx(est % (2 * math.pi), abs=1e-9)


def test_moving_subwindows_use_a_10cm_sphere():
    t = np.arange(0, 20, 0.04)
    pos = np.zeros((len(t), 3))
    # sub-windows 2 and 4 (0-based) move 6 cm from their mean; the others 4 cm
    for k in range(5):
        m = (t >= 4 * k) & (t < 4 * k + 4)
        amp = 0.06 if k in (2, 4) else 0.04
        pos[m, 0] = amp * np.sin(2 * np.pi * t[m] / 4.0)
    moving = moving_subwindows(t, pos, 20.0, 5, 4.0, 0.10)
    assert list(moving) == [False, False, True, False, True]


def test_considerable_motion_means_no_10cm_sphere_holds_the_points():
    # 99 samples at rest and one 9 cm away fit in a 10-cm sphere (centred between them),
    # although the farthest point is 8.9 cm from their mean
    p = np.zeros((100, 3))
    p[0, 0] = 0.09
    assert enclosing_radius(p) == pytest.approx(0.045)
    assert not leaves_sphere(p, 0.10)
    p[0, 0] = 0.11
    assert leaves_sphere(p, 0.10)
    # the vertices of a regular tetrahedron of circumradius r (and points inside): radius r,
    # larger than half the largest distance (the lower bound), so the exact test decides
    r = 0.054
    tet = r * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3)
    pts = np.vstack([tet, 0.3 * np.random.default_rng(0).uniform(-r, r, (40, 3))]) + [0.2, 0.5, 0.9]
    assert enclosing_radius(pts) == pytest.approx(r, rel=1e-9)
    assert leaves_sphere(pts, 0.10) and not leaves_sphere(pts, 0.11)
    edge = np.linalg.norm(tet[:, None] - tet[None], axis=-1).max()
    assert edge / 2 < 0.05 < r  # half the edge (the set's diameter) is inside the tolerance


def _feed(est: HeadingEstimator, delta_fn, t_end, step, moving=True, horizontal=True, t0=0.0, imu_error=None):
    """Windows of synthetic data: a_I = Rz(-delta(t)) p_R (plus ``imu_error(t)`` (N, 3))."""
    t_all, pos_all, acc_all = _accelerations(int((t_end - t0) * 25) + 1)
    t_all = t_all + t0
    if not moving:
        pos_all = pos_all * 0.1
        acc_all = acc_all * 0.1
    if not horizontal:
        acc_all[:, :2] = 0.0
        pos_all[:, 2] = 0.9 + 0.2 * np.sin(t_all)
    out = []
    for tn in np.arange(t0 + step, t_end + 1e-9, step):
        m = (t_all > tn - 25.0) & (t_all <= tn)
        t, p, a = t_all[m], pos_all[m], acc_all[m]
        d = delta_fn(t)
        a_I = np.stack([_rz(-x) @ v for x, v in zip(d, a)])
        if imu_error is not None:
            a_I = a_I + imu_error(t)
        out.append(est.update(float(tn), t, a_I, a, p))
    return out


def test_published_window_logic_two_step_then_converged_one_step():
    est = HeadingEstimator(PUBLISHED)
    res = _feed(est, lambda t: np.full_like(t, 100 * DEG), 60.0, 5.0)
    verdicts = [r.verdict for r in res]
    assert verdicts[:3] == ["short"] * 3  # the first 20 s window at t = 20
    accepted = [r for r in res if r.verdict == "accepted"]
    assert all(abs(r.estimate / DEG - 100) < 1e-6 for r in accepted)
    # converged after five consistent estimates (t = 40 s)
    assert [r.converged for r in res].index(True) == verdicts.index("accepted") + 4
    assert est.offset(61.0) == pytest.approx(100 * DEG)


def test_estimate_holds_without_motion_and_without_horizontal_excitation():
    est = HeadingEstimator(DEFAULT)
    _feed(est, lambda t: np.full_like(t, -20 * DEG), 40.0, 4.0)
    assert est.converged
    held = est.offset(40.0)
    still = _feed(est, lambda t: np.full_like(t, 30 * DEG), 80.0, 4.0, moving=False, t0=40.0)
    assert all(r.verdict in ("short", "no_motion") for r in still) and still[-1].verdict == "no_motion"
    vertical = _feed(est, lambda t: np.full_like(t, 30 * DEG), 120.0, 4.0, horizontal=False, t0=80.0)
    assert all(r.verdict in ("short", "low_excitation", "no_motion") for r in vertical)
    assert "low_excitation" in [r.verdict for r in vertical]
    assert est.offset(120.0) == pytest.approx(held, abs=1e-6)


def test_default_converges_fast_and_follows_a_drifting_offset():
    rate = 0.5 * DEG  # rad/s
    est = HeadingEstimator(DEFAULT.with_(lag_compensation=False))  # these signals are not low-passed
    res = _feed(est, lambda t: 50 * DEG + rate * t, 120.0, 4.0)
    t_conv = next(r.t for r in res if r.converged)
    assert t_conv <= 20.0
    assert est.rate == pytest.approx(rate, rel=0.05)
    # the applied offset at the update time is the drifting truth, not the window's centre
    for r in res[-5:]:
        assert abs(r.offset - (50 * DEG + rate * r.t)) < 0.3 * DEG
    pub = HeadingEstimator(PUBLISHED)
    res_p = _feed(pub, lambda t: 50 * DEG + rate * t, 120.0, 5.0)
    lag = [abs(r.offset - (50 * DEG + rate * r.t)) / DEG for r in res_p if r.offset is not None][-5:]
    assert min(lag) > 3.0  # the published variant lags by half a window of drift


def test_outliers_are_rejected_once_converged():
    est = HeadingEstimator(DEFAULT)
    _feed(est, lambda t: np.full_like(t, 10 * DEG), 40.0, 4.0)
    before = est.offset(40.0)
    res = _feed(est, lambda t: np.full_like(t, 60 * DEG), 48.0, 4.0, t0=40.0)
    assert res[-1].verdict == "outlier"
    assert est.offset(48.0) == pytest.approx(before, abs=1e-6)


def test_params_are_validated():
    with pytest.raises(ValueError, match="solver"):
        HeadingParams(solver="newton")
    with pytest.raises(ValueError, match="window_s"):
        HeadingParams(window_s=-1)
    with pytest.raises(ValueError, match="detrend"):
        HeadingParams(detrend="cubic")
    assert PUBLISHED.window_s == 20 and PUBLISHED.step_s == 5 and PUBLISHED.coarse_step_deg == 5
    assert PUBLISHED.gyr_cutoff_hz == 2.5 and PUBLISHED.acc_cutoff_hz == 0.5 and PUBLISHED.solver is Solver.GRID
    # the vocabularies are enums, given and written as the same strings as before
    p = HeadingParams(solver="closed", detrend="mean")
    assert p.solver is Solver.CLOSED and p.detrend is Detrend.MEAN and DEFAULT.detrend is Detrend.LINEAR
    with pytest.raises(ValueError, match=r"HeadingParams.detrend: expected one of \['none', 'mean', 'linear'\]"):
        HeadingParams(detrend="cubic")
    assert json.dumps({Verdict.NO_MOTION: 1, "v": Verdict.ACCEPTED}) == '{"no_motion": 1, "v": "accepted"}'


def test_detrend_mean_and_linear_remove_what_they_name():
    """An offset (mean) or a ramp (linear) added to the IMU signal costs no accuracy once
    removed, and biases the estimate when it is not."""
    est_ok = {}
    for kind, bias in ((Detrend.MEAN, lambda t: np.array([0.3, -0.2, 0.0])),
                       (Detrend.LINEAR, lambda t: np.outer(t - t.mean(), [0.02, 0.01, 0.0]))):
        for d in (Detrend.NONE, kind):
            est = HeadingEstimator(DEFAULT.with_(detrend=d, lag_compensation=False, drift=False, min_coherence=0.0))
            _feed(est, lambda t: np.full_like(t, 40 * DEG), 40.0, 4.0, imu_error=bias)
            est_ok[kind, d] = abs(est.offset(40.0) / DEG - 40.0)
        assert est_ok[kind, kind] < 0.5 < est_ok[kind, Detrend.NONE]


def test_a_drift_of_one_degree_per_second_converges_like_a_constant_offset():
    # 1 deg/s moves the offset 4 deg between two 4-s updates, beyond the 3-deg agreement; the
    # drift line through the converging windows removes it (HeadingParams.converging_rate)
    rate = 1.0 * DEG
    p = DEFAULT.with_(lag_compensation=False)
    t_conv = {}
    for name, params in (("with", p), ("without", p.with_(converging_rate=False))):
        est = HeadingEstimator(params)
        res = _feed(est, lambda t: 50 * DEG + rate * t, 60.0, 4.0)
        t_conv[name] = next((r.t for r in res if r.converged), math.inf)
    assert t_conv["with"] <= 28.0  # first estimate at 8 s, a rate after three, then three agreeing
    assert t_conv["without"] > 60.0

"""Cable robot: Eq. 13, rope geometry round trips, exact elbow without faults, fault statistics."""
from dataclasses import replace

import numpy as np
import pytest

from tracking.sim.analytic_motion import AnalyticMotion
from tracking.rope_geometry import (PROXIMAL, WRIST, direction_from_tilt, elbow_from_cuffs, ends_from_ropes,
                                    outlet_positions, rope_measurements, tilt_angles)
from tracking.sim.cable_robot import (cuff_attachment_points, direction_change_times, draw_swings, oscillation_offsets,
                                      simulate_robot)
from tracking.sim.sensor_config import SensorConfig

IDEAL = SensorConfig.ideal().robot
T = np.arange(1, 3001) / 25.0  # 120 s at 25 Hz


def robot_with(**on):
    cfg = IDEAL
    for name in on:
        cfg = replace(cfg, **{name: replace(getattr(cfg, name), enabled=True)})
    return cfg


def test_eq13_extrapolates_the_cuff_line():
    w = np.array([[0.3, 0.4, 0.1]])
    p = np.array([[0.3, 0.2, 0.1]])
    assert np.allclose(elbow_from_cuffs(w, p, 0.07), [[0.3, 0.13, 0.1]])
    # scale-free in the cuff distance, exact for points on a line
    rng = np.random.default_rng(0)
    e, u = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert np.allclose(elbow_from_cuffs(e + 0.25 * u, e + 0.06 * u, 0.06), e)


def test_tilt_angles_round_trip_and_convention():
    rng = np.random.default_rng(1)
    u = rng.normal(size=(200, 3))
    u[:, 2] = -np.abs(u[:, 2]) - 0.2
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert np.allclose(direction_from_tilt(tilt_angles(u)), u)
    down_right = np.array([np.sin(0.3), 0.0, -np.cos(0.3)])
    assert np.allclose(tilt_angles(down_right), [0.3, 0.0])
    outlets = np.array([[0.0, 0.4, 0.7], [0.2, 0.1, 0.7]])
    ends = outlets + 0.8 * u[:20].reshape(10, 2, 3)
    L, d = rope_measurements(outlets, ends)
    assert np.allclose(L, 0.8) and np.allclose(ends_from_ropes(outlets, L, d), ends)


def test_outlets_are_above_the_shoulder_and_mirrored_for_the_left_arm():
    sh = np.array([0.2, 0.0, 1.1])
    right, left = outlet_positions(IDEAL.outlet_wrist_m, IDEAL.outlet_proximal_m, sh, "right"), \
        outlet_positions(IDEAL.outlet_wrist_m, IDEAL.outlet_proximal_m, sh, "left")
    assert (right[:, 2] > sh[2] + 0.5).all()
    assert np.allclose(right[:, 0] - sh[0], -(left[:, 0] - sh[0])) and np.allclose(right[:, 1:], left[:, 1:])


@pytest.mark.parametrize("side", ["right", "left"])
def test_without_faults_cuffs_and_eq13_elbow_are_exact(side):
    m = AnalyticMotion(duration=121.0, arm_side=side)
    r = simulate_robot(m, T, IDEAL, side, seed=0)
    kin = m.evaluate(T)
    assert np.abs(r.elbow - kin.elbow).max() < 1e-3  # acceptance: within 1 mm
    assert np.abs(r.elbow - kin.elbow).max() < 1e-9  # in fact exact
    assert np.allclose(np.stack([r.wrist, r.proximal], 1), r.true_cuffs, atol=1e-12)
    # attachment points on the forearm axis at the configured distances
    cuffs = cuff_attachment_points(kin, IDEAL)
    assert np.allclose(np.linalg.norm(cuffs[:, PROXIMAL] - kin.elbow, axis=1), IDEAL.cuff_to_elbow_m)
    assert np.allclose(np.linalg.norm(cuffs[:, WRIST] - kin.wrist, axis=1), IDEAL.wrist_cuff_to_wrist_m)
    assert len(r.oscillation_events) == 0 and r.slack == []


def test_rope_noise_gives_about_5_mm_cuff_error():
    m = AnalyticMotion(duration=121.0)
    r = simulate_robot(m, T, robot_with(noise=True), "right", seed=3)
    err = np.linalg.norm(np.stack([r.wrist, r.proximal], 1) - r.true_cuffs, axis=2)
    rms = np.sqrt((err**2).mean(axis=0))
    assert ((rms > 0.004) & (rms < 0.0065)).all(), rms
    lengths, _ = rope_measurements(r.outlets, r.true_cuffs)
    assert np.allclose((r.lengths - lengths).std(axis=0), IDEAL.noise.length_std_m, rtol=0.1)


def test_direction_changes_are_the_jerk_peaks_of_corner_strokes():
    # rectangle-like motion: minimum-jerk strokes of 1.2 s between corners
    t = np.arange(0, 2400) / 100.0
    tau = (t % 1.2) / 1.2
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    k = (t // 1.2).astype(int) % 4
    corners = np.array([[0, 0, 0], [0, 0.3, 0], [-0.4, 0.3, 0], [-0.4, 0, 0], [0, 0, 0]], float)
    hand = corners[k] + s[:, None] * (corners[k + 1] - corners[k])
    ev = direction_change_times(t[::4], hand[::4], IDEAL.oscillation.trigger_jerk_m_s3, 0.1, 0.5)
    assert len(ev) == 19  # every corner after the start
    assert np.abs((ev + 0.6) % 1.2 - 0.6).max() <= 0.041
    # a smooth circle has no turns
    circ = 0.2 * np.stack([np.cos(t), np.sin(t), 0 * t], -1)
    assert len(direction_change_times(t[::4], circ[::4], 0.0, 0.1, 0.5)) == 0


def test_rope_oscillation_about_1_cm_at_2_hz_decaying():
    t = np.arange(0, 250) / 25.0
    dirs = np.broadcast_to(np.array([0.0, 0.0, -1.0]), (len(t), 2, 3))
    osc = IDEAL.oscillation
    amps, freqs = [], []
    for seed in range(10):
        swings = draw_swings(t, np.array([2.0]), lambda idx: dirs[idx], osc, np.random.default_rng(seed))
        d = oscillation_offsets(t, 0, swings, osc.decay_s)
        assert np.abs(d[t < 2.0]).max() == 0.0 and np.abs(d[:, :, 2]).max() < 1e-15  # perpendicular
        mag = np.linalg.norm(d[:, WRIST], axis=1)
        amps.append(mag.max())
        assert mag[(t > 4.0)].max() < 0.03 * mag.max()  # decayed 2 s later
        c = d[(t >= 2.0) & (t < 4.0), WRIST] @ (d[np.argmax(mag), WRIST] / mag.max())
        freqs.append(np.count_nonzero(np.diff(np.sign(c[1:])) != 0) / 2 / 2.0)
    assert 0.008 < np.mean(amps) < 0.012 and max(amps) < 0.0135  # about 1 cm
    assert 1.5 <= np.mean(freqs) <= 2.5  # about 2 Hz


def test_rope_oscillation_in_the_robot_readings():
    m = AnalyticMotion(duration=121.0)
    cfg = replace(IDEAL, oscillation=replace(IDEAL.oscillation, enabled=True, trigger_jerk_m_s3=0.1,
                                             trigger_max_speed_m_s=10.0))
    r = simulate_robot(m, T, cfg, "right", seed=5)
    assert len(r.oscillation_events) >= 20
    err = np.linalg.norm(np.stack([r.wrist, r.proximal], 1) - r.true_cuffs, axis=2)
    assert 0.005 < err.max() < 0.03 and err[T < r.oscillation_events[0]].max() < 1e-12
    # the swing is lateral to the rope: the rope lengths barely change
    lengths, _ = rope_measurements(r.outlets, r.true_cuffs)
    assert np.abs(r.lengths - lengths).max() < 0.003


def test_slack_bursts_lengthen_one_rope_briefly():
    m = AnalyticMotion(duration=601.0)
    t = np.arange(1, 15001) / 25.0
    r = simulate_robot(m, t, robot_with(slack=True), "right", seed=2)
    assert 1 <= len(r.slack) <= 15  # 0.5 per minute over 10 min
    lengths, _ = rope_measurements(r.outlets, r.true_cuffs)
    excess = r.lengths - lengths
    assert excess.min() >= 0 and 0.015 < excess.max() <= 0.0401
    inside = np.zeros_like(excess, dtype=bool)
    for t0, rope in r.slack:
        inside[(t >= t0) & (t <= t0 + 0.5), rope] = True
    assert np.abs(excess[~inside]).max() < 1e-12  # only during the bursts, only on their rope
    assert all(excess[(t >= t0) & (t <= t0 + 0.5), rope].max() > 0.015 for t0, rope in r.slack)


def test_same_seed_same_robot_readings():
    m = AnalyticMotion(duration=31.0)
    t = T[:750]
    cfg = SensorConfig().robot
    a, b = simulate_robot(m, t, cfg, "right", 8), simulate_robot(m, t, cfg, "right", 8)
    assert np.array_equal(a.elbow, b.elbow) and np.array_equal(a.deflection, b.deflection)
    assert not np.allclose(a.elbow, simulate_robot(m, t, cfg, "right", 9).elbow)


def test_slack_bursts_are_a_poisson_process_in_time_order():
    from tracking.sim.cable_robot import slack_bursts
    from tracking.sim.sensor_config import RopeSlackConfig, fault_rng

    cfg = RopeSlackConfig(rate_per_min=2.0)
    long = slack_bursts(3600.0, cfg, fault_rng(7, "robot.slack"))
    short = slack_bursts(600.0, cfg, fault_rng(7, "robot.slack"))
    assert short == long[: len(short)] and long[len(short)][0] > 600.0 - cfg.duration_s  # a prefix
    assert 90 <= len(long) <= 150  # 120 expected in an hour
    gaps = np.diff([0.0] + [b[0] for b in long])
    assert np.mean(gaps) == pytest.approx(30.0, rel=0.2) and {b[1] for b in long} == {0, 1}
    assert slack_bursts(600.0, RopeSlackConfig(rate_per_min=0.0), fault_rng(7, "robot.slack")) == []


def test_slack_of_short_windows_is_the_slack_of_the_whole_time_line():
    # the live patient asks for the slack 0.03-0.1 s at a time: a window must get exactly
    # what the whole session's time line has there, bursts straddling its ends included
    from tracking.sim.cable_robot import slack_bursts, slack_excess
    from tracking.sim.sensor_config import RopeSlackConfig, fault_rng

    cfg = RopeSlackConfig(rate_per_min=6.0)
    bursts = slack_bursts(600.0, cfg, fault_rng(3, "robot.slack"))
    t = np.arange(1, 15001) / 25.0
    whole = slack_excess(t, bursts, cfg)
    assert np.count_nonzero(whole) > 100
    for i0 in range(0, len(t), 3):  # windows of 3 samples (0.12 s)
        assert np.array_equal(slack_excess(t[i0:i0 + 3], bursts, cfg), whole[i0:i0 + 3])
    assert slack_excess(t[:0], bursts, cfg).shape == (0, 2)

"""Rope slack seen by the IMU and the robot together (tracking.inertial.slack, issue 11 case 6):
the math on analytic cases, the detector on a synthetic arm whose rope goes slack while the
IMU shows the rotation the robot's elbow does not follow, and whole sessions with bursts."""
from __future__ import annotations

import numpy as np
import pytest

from tracking.inertial.slack import (ArmSlackDetector, ArmSlackParams, line_prediction, rope_directions, slack_scores,
                                     slack_signatures)
from tracking.inertial.slack_bridge import bridge
from tracking.rope_geometry import elbow_from_cuffs, normalize, tilt_angles

L_A, L_P, D_PW = 0.30, 0.07, 0.20
OUTLETS = np.array([[0.05, 0.45, 0.70], [0.20, 0.15, 0.70]])  # wrist, proximal rope (shoulder at 0)


def _arm(t: float, shoulder=np.zeros(3)):
    """A right arm on a table: the upper arm swings forward and back about a shoulder at
    ``shoulder`` (0.6 rad/s peak), the forearm points forward. Returns x_A, elbow, proximal
    and wrist cuffs, the rope directions' deflection angles (truth, no slack)."""
    a = 0.35 * np.sin(2 * np.pi * t / 4.0)
    x_A = normalize(np.array([0.25 + 0.1 * np.cos(a), 0.35 + 0.3 * np.sin(a), -0.85]))
    e = shoulder + L_A * x_A
    f = normalize(np.array([0.1 * np.sin(a), 1.0, 0.05]))
    p, w = e + L_P * f, e + (L_P + D_PW) * f
    u = normalize(np.stack([w, p]) - (OUTLETS + shoulder))
    return x_A, e, p, w, tilt_angles(u)


def _slack(p, w, defl, eps_w: float, eps_p: float, l_p: float = L_P):
    """The robot's reading with excess rope eps (m) on each rope: cuffs moved along the rope."""
    u = np.array(rope_directions(defl))
    w2, p2 = w + eps_w * u[0], p + eps_p * u[1]
    return w2, p2, elbow_from_cuffs(w2, p2, l_p)


def test_signatures_are_the_first_order_effect_of_excess_rope_on_eq13():
    x_A, e, p, w, defl = _arm(0.7)
    sig = np.array(slack_signatures(w, p, e, rope_directions(defl)))
    eps = 1e-4
    for row, (ew, ep) in enumerate(((eps, 0.0), (0.0, eps), (eps, eps))):
        w2, p2, e2 = _slack(p, w, defl, ew, ep)
        d2 = np.linalg.norm(p2 - w2) - np.linalg.norm(p - w)
        np.testing.assert_allclose(sig[row], np.concatenate([e2 - e, [d2], w2 - w]) / eps, atol=2e-3)
    # the proximal rope moves the elbow more than the excess, the wrist rope a fraction l_p/d of it
    assert np.linalg.norm(sig[1, :3]) > 1.0 > 0.5 > np.linalg.norm(sig[0, :3])


def test_a_source_reporting_one_point_has_no_ropes_to_go_slack():
    det = ArmSlackDetector()
    x_A = np.array([0.0, 0.6, -0.8])
    flags = [det.check(t, e, e, e, None, x_A, 0.0) for t, e in
             ((t, np.array([0.3 * np.sin(3 * t), 0.2 * t, 0.1 * (t > 1)])) for t in np.arange(0, 2, 0.04))]
    assert not any(flags)


def test_scores_recover_the_excess_and_pick_the_rope():
    x_A, e, p, w, defl = _arm(1.3)
    sig = np.array(slack_signatures(w, p, e, rope_directions(defl)))
    sigma = np.full(7, 0.005)
    for h, eps in ((0, 0.10), (1, 0.04), (2, 0.04)):  # the wrist rope moves the elbow least
        excess, score = slack_scores(eps * sig[h], sigma, sig)
        assert excess[h] == pytest.approx(eps, rel=1e-9)
        assert score[h] == pytest.approx(np.max(score)) and score[h] > 5
    excess, score = slack_scores(-0.04 * sig[2], sigma, sig)  # the rope shorter than taut: not slack
    assert score[2] < 0
    z_only = np.array([np.nan, np.nan, -0.04, 0.0, np.nan, np.nan, np.nan])  # no heading, no hand line: z alone
    excess, score = slack_scores(z_only, sigma, sig)
    assert np.isfinite(score).all() and score[2] > 5


def test_line_prediction_is_exact_on_a_line_and_skips_nan_columns():
    t = np.linspace(0.0, 0.5, 13)
    v = np.column_stack([1.0 + 2.0 * t, -t, np.full(13, np.nan)])
    np.testing.assert_allclose(line_prediction(t, v, 0.8)[:2], [2.6, -0.8])
    assert np.isnan(line_prediction(t, v, 0.8)[2])


def test_bridge_joins_the_elbows_before_and_after_a_burst():
    out = bridge(np.array([1.0, 1.5, 2.0]), 1.0, np.zeros(3), 2.0, np.array([0.2, 0.0, -0.1]))
    np.testing.assert_allclose(out, [[0, 0, 0], [0.1, 0, -0.05], [0.2, 0, -0.1]])


def _run(bursts, shoulder_velocity=np.zeros(3), heading=True, noise=0.0, seed=0, t_end=12.0, shoulder_path=None,
         detector=False):
    """The detector over a synthetic session at 25 Hz; bursts: [(t0, t1, eps_w, eps_p)];
    the shoulder at shoulder_velocity t, plus shoulder_path(t) (m) if given. Returns times
    and flags (and the detector, with ``detector``)."""
    rng = np.random.default_rng(seed)
    det = ArmSlackDetector(ArmSlackParams())
    ts = np.arange(0.0, t_end, 0.04)
    flags = []
    for t in ts:
        x_A, e, p, w, defl = _arm(t, shoulder_velocity * t + (0.0 if shoulder_path is None else shoulder_path(t)))
        ew = sum(b[2] for b in bursts if b[0] <= t < b[1])
        ep = sum(b[3] for b in bursts if b[0] <= t < b[1])
        w, p, e = _slack(p, w, defl, ew, ep)
        w, p = w + rng.normal(0, noise, 3), p + rng.normal(0, noise, 3)
        e = elbow_from_cuffs(w, p, L_P)
        x = x_A.copy()
        if not heading:
            x[:2] = np.nan
        flags.append(det.check(t, w, p, e, defl, x, L_A))
    return (ts, np.array(flags), det) if detector else (ts, np.array(flags))


@pytest.mark.parametrize("heading", [True, False])
@pytest.mark.parametrize("eps_w, eps_p", [(0.05, 0.05), (0.0, 0.03), (0.12, 0.0), (0.03, 0.0)])
def test_a_rope_that_goes_slack_while_the_imu_shows_the_rotation_is_flagged(heading, eps_w, eps_p):
    # the IMU rotates with the arm throughout; during [4, 4.6) s the robot's elbow does not follow
    # (3 cm on the wrist rope moves the elbow 1 cm: the wrist cuff's jump of 3 cm tells it)
    t, flags = _run([(4.0, 4.6, eps_w, eps_p)], heading=heading, noise=0.002)
    burst = (t >= 4.0) & (t < 4.6)
    assert flags[burst].mean() >= 0.9
    assert not flags[~burst].any()


def test_an_arm_moving_with_its_shoulder_is_not_slack():
    # the trunk carries the shoulder at 10 cm/s while the arm swings: the robot and the IMU agree
    t, flags = _run([], shoulder_velocity=np.array([0.06, 0.08, -0.01]), noise=0.002)
    assert not flags.any()


def _drop(t: float, t0: float = 4.0, depth: float = 0.045, length: float = 0.5) -> np.ndarray:
    """A shoulder that sinks by depth m in length s from t0 s (a smooth cosine ramp)."""
    w = min(max((t - t0) / length, 0.0), 1.0)
    return np.array([0.0, 0.0, -depth * (1.0 - np.cos(np.pi * w)) / 2.0])


def test_a_moved_shoulder_that_the_imu_agrees_with_is_accepted_after_the_episode_limit():
    # the shoulder sinks 4.5 cm in 0.5 s and stays; the elbow moves with it continuously
    p = ArmSlackParams()
    t, flags = _run([], shoulder_path=_drop, noise=0.002)
    assert not flags[t < 4.0].any()
    assert not flags[t >= 4.0 + p.accept_after_s + 0.6].any()


@pytest.mark.parametrize("heading", [True, False])
def test_long_slack_stays_flagged_until_the_rope_is_taut(heading):
    # 10 cm on both ropes for 10 s (longer than the episode limit): the elbow jumps while the
    # IMU's upper arm does not turn, and jumps back when the rope is taut (chaos seed 2 run 182)
    t, flags = _run([(3.0, 13.0, 0.10, 0.10)], heading=heading, noise=0.002, t_end=18.0)
    burst = (t >= 3.0) & (t < 13.0)
    assert flags[burst].all()
    assert not flags[(t < 3.0) | (t >= 13.2)].any()


def test_a_step_episode_that_never_ends_is_released_at_its_cap_and_says_so():
    # the proximal cuff re-strapped 4 cm further along its rope at 3 s, for good: a step that
    # slack explains, but the rope is never "taut again"; before, the episode lasted to the
    # streams' end (every cycle unjudged). A rope tensioned at its drive's force is not slack
    # for minutes: past max_step_episode_s the reference restarts (the detector counts it)
    p = ArmSlackParams()
    t, flags, det = _run([(3.0, 60.0, 0.0, 0.04)], noise=0.002, t_end=60.0, detector=True)
    assert flags[(t >= 3.0) & (t < 3.0 + p.max_step_episode_s - 0.1)].all()
    assert not flags[t >= 3.0 + p.max_step_episode_s + 0.2].any()
    assert det.released == [pytest.approx(3.0 + p.max_step_episode_s, abs=0.05)]

    # the tracker's two tests together tell the stream guard (the state's flag)
    from tracking.hal import RobotSample
    from tracking.inertial.slack import InertialSlack

    held = []
    both = InertialSlack(0.015, p, hold=lambda flag, t, detail: held.append((flag, t)))
    for k in range(len(t)):
        x_A, e, pc, w, defl = _arm(t[k])
        w, pc, e = _slack(pc, w, defl, 0.0, 0.04 if t[k] >= 3.0 else 0.0)
        both.check(t[k], RobotSample(t[k], w, pc, e, None, defl), x_A, L_A)
    assert held == [("slack_released", pytest.approx(3.0 + p.max_step_episode_s, abs=0.05))]


@pytest.mark.parametrize("eps_w, eps_p", [(0.0, 0.15), (0.15, 0.0), (0.15, 0.15)])
def test_a_rope_taut_again_after_slack_the_reference_took_in_is_not_slack(eps_w, eps_p):
    # slack from the start (the reference is built on it, as after a gap of the streams):
    # the rope going taut at 6 s is a step that no slack explains (Eq. S10), so the taut
    # samples are used (chaos seed 2 run 59: a step episode to the session's end before)
    t, flags = _run([(0.0, 6.0, eps_w, eps_p)], noise=0.002, t_end=10.0)
    assert not flags[t >= 6.0].any()


@pytest.mark.slow
@pytest.mark.parametrize("subject, seed, size, ropes", [("S2", 3, 0.08, "both"), ("S4", 1, 0.20, "both"),
                                                         ("S5", 2, 0.05, "proximal")])
def test_sessions_with_slack_bursts_judge_no_cycle_wrong(subject, seed, size, ropes):
    from tracking.evaluation.inertial.slack import SlackRun, evaluate_run

    r = evaluate_run(SlackRun(subject, seed, size, ropes))
    assert r["bursts"] >= 5
    assert r["wrong"] == 0, r["wrong_cycles"]
    assert r["flagged"] >= 0.9 * r["bursts"]
    assert r["judged"] >= 0.5 * r["cycles"]  # slack costs some cycles, not the session


@pytest.mark.slow
def test_the_game_leaves_cycles_spoiled_by_slack_unjudged_and_says_why(tmp_path):
    """Through the game (SessionRunner): 20-cm slack on both ropes for 1.6 s of every 2 s
    from 40 to 60 s (the cuff distance hardly changes). The cycles there are unjudged, their
    reason in session.json names the slack; no cycle is judged against its truth label."""
    from game.runner import SessionRunner, UntilSourceEnds
    from game.settings import PatientSettings
    from tracking.level import load_level
    from tracking.sim.source import SimulatedSource
    from tracking.sources.faults import Fault, FaultySource

    sensors = tmp_path / "sensors.toml"
    sensors.write_text("[robot.slack]\nenabled = false\n")
    sim = SimulatedSource("S1", "demo", seed=0, sensors=str(sensors), duration=75.0)
    bursts = [Fault("rope_slack", "robot", t0, t0 + 1.6, value=0.20) for t0 in np.arange(40.0, 60.0, 2.0)]
    r = SessionRunner(FaultySource(sim, bursts), PatientSettings(), load_level("rectangle"), out_dir=tmp_path / "s",
                      hold_s=1.0, path_centre=sim.motion.path.centre, end=UntilSourceEnds())
    t = 0.0
    while not r.finished:
        t += 0.05
        r.advance_to(t)
    cycles = r.close()["cycles"]
    spoiled = [c for c in cycles if c["t_start"] >= 40.0 and c["t_end"] <= 60.0]
    assert spoiled and all(c["verdict"] == "unjudged" and "(why: robot rope slack)" in c["reason"] for c in spoiled)
    judged = [c for c in cycles if c["verdict"] != "unjudged" and c["truth_label"] in ("proper", "compensatory")]
    assert len(judged) >= 4 and all(c["verdict"] == c["truth_label"] for c in judged)


def test_no_score_exceeds_the_normalised_residual():
    from tracking.inertial.slack import could_score

    x_A, e, p, w, defl = _arm(0.9)
    sig = slack_signatures(w, p, e, rope_directions(defl))
    sigma = np.array([0.004, 0.006, 0.003, 0.005, 0.004, 0.004, 0.006])
    rng = np.random.default_rng(2)
    for _ in range(200):
        r = rng.normal(size=7) * sigma * rng.uniform(0.5, 8.0)
        if rng.uniform() < 0.3:
            r[:2] = np.nan  # no heading yet
        _, score = slack_scores(r, sigma, sig)
        for on in (3.0, 5.0):
            if max(score) >= on:
                assert could_score(r, sigma, on)
    assert not could_score([0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0], sigma, 5.0)
    assert could_score([0.0, 0.0, 0.02, 0.0, 0.0, 0.0, 0.0], sigma, 5.0)


def test_the_detectors_median_is_numpys():
    from tracking.inertial.slack import median

    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 124, 125):
        v = rng.normal(size=n) * 0.01
        assert median(v.tolist()) == np.median(v)


@pytest.mark.slow
def test_a_long_burst_is_rejected_to_its_end_and_a_robot_backlog_is_not_taken_for_slack():
    """A simulated session: the robot stalls for 10.9 s and then sends its backlog (chaos seed
    2 run 21: the backlog's elbows were compared with the IMU's x_A of 11 s later, taken for a
    step of slack and rejected to the session's end), then 15 cm of slack on both ropes for
    10 s (chaos runs 63, 133, 196: accepted as a lasting change after 2 s before)."""
    from tracking.sim.source import SimulatedSource
    from tracking.sources.faults import Fault, FaultySource
    from tracking.inertial.tracker import make_inertial_tracker

    sim = SimulatedSource("S4", "demo", seed=0, duration=60.0)
    faults = [Fault("stall", "robot", 12.5, 23.4, backlog=True), Fault("rope_slack", "robot", 36.0, 46.0, value=0.15)]
    src = FaultySource(sim, faults, seed=1)
    tracker = make_inertial_tracker(src.info)
    states = [st for s in src if (st := tracker.push(s)) is not None]
    t = np.array([s.t for s in states])
    rejected = np.array([s.elbow is None and "rope_slack" in s.flags for s in states])
    assert rejected[(t >= 36.0) & (t < 46.0)].all()
    after = (t >= 46.1) | ((t >= 25.0) & (t < 36.0))
    assert after.sum() > 300 and rejected[after].mean() < 0.02

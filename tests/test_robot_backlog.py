"""A robot backlog after a stall (issue 11): every robot sample is paired with the IMU's
orientation at its own time, never with the IMU's newest one (tracking.inertial.tracker)."""
from __future__ import annotations

import numpy as np
import pytest

from tracking.evaluation import metrics as M


def _session(stall: tuple[float, float], duration: float = 50.0):
    from tracking.inertial.tracker import make_inertial_tracker
    from tracking.sim.source import SimulatedSource
    from tracking.sources.faults import Fault, FaultySource

    sim = SimulatedSource("S4", "demo", seed=0, duration=duration)
    src = FaultySource(sim, [Fault("stall", "robot", stall[0], stall[1], backlog=True)], seed=1)
    tracker = make_inertial_tracker(src.info)
    states = [st for s in src if (st := tracker.push(s)) is not None]
    return states, sim.truth


@pytest.mark.slow
def test_a_robot_backlog_after_a_stall_gets_the_shoulders_of_its_own_time_or_none():
    """The robot is silent from 32 s to 36 s (the heading converged), then sends its 4 s of held samples at once: the
    IMU is 4 s ahead of them. Each state published for a robot sample has a shoulder within
    the normal error of the truth (the error of the session's clean stretch), or none and a
    flag; before, the backlog got the IMU's newest upper arm, shoulders off by its 4 s of
    motion."""
    states, truth = _session((32.0, 36.0))
    robot = [s for s in states if "robot_lost" not in s.flags and s.shoulder is not None]
    t = np.array([s.t for s in robot])
    err = M.position_error(np.array([s.shoulder for s in robot]), truth.interpolate(t, "shoulder"))
    clean = (t > 26.0) & (t < 31.5)
    backlog = (t >= 32.0) & (t < 36.0)
    assert clean.sum() > 120
    normal = np.percentile(err[clean], 99)
    assert normal < 0.05
    # every backlog sample that has a shoulder has one of its time (none of them are lost)
    assert backlog.sum() > 0.8 * 4.0 * 25
    assert err[backlog].max() < max(normal * 1.5, normal + 0.01)


def test_a_robot_sample_older_than_the_imu_history_has_no_shoulder_and_says_why():
    """A synthetic session whose robot stalls from 40 s to 80 s and then sends its held
    samples: the IMU history (the heading window with its settling and two steps, 35 s)
    reaches back to 45 s then; the samples before that have no shoulder and the flag
    ``robot_backlog``, the later ones the shoulder of their own time."""
    from tracking.hal import RobotSample
    from tracking.inertial.tracker import make_inertial_tracker
    from tracking.sim.analytic_arm import synthetic_session

    info, samples, truth = synthetic_session(82.0, seed=3, gyro_noise=0.005, acc_noise=0.05, pos_noise=0.002)
    held = [s for s in samples if isinstance(s, RobotSample) and 40.0 <= s.t < 80.0]
    order = [s for s in samples if not (isinstance(s, RobotSample) and 40.0 <= s.t < 80.0)]
    k = next(i for i, s in enumerate(order) if s.t >= 80.0)
    tracker = make_inertial_tracker(info)
    states = [st for s in order[:k] + held + order[k:] if (st := tracker.push(s)) is not None]
    robot = [s for s in states if "robot_lost" not in s.flags]
    t = np.array([s.t for s in robot])
    j = np.searchsorted(truth["t_robot"], t)
    assert np.allclose(truth["t_robot"][j], t)
    true = truth["shoulder"][j]
    has = np.array([s.shoulder is not None for s in robot])
    backlog = (t >= 40.0) & (t < 80.0)
    # the history's beginning: 35 s before the flush, less the rows its buffer moves at once
    boundary = t[backlog & has].min()
    assert 44.0 < boundary < 47.0
    old = backlog & (t < boundary)
    assert all(robot[i].shoulder is None and "robot_backlog" in robot[i].flags and robot[i].status == "degraded"
               for i in np.flatnonzero(old))
    paired = backlog & (t >= boundary)
    assert has[paired].all()
    clean = (t > 25.0) & (t < 40.0)
    assert has[clean].all()
    err = {k: M.position_error(np.array([robot[i].shoulder for i in np.flatnonzero(m)]), true[m])
           for k, m in (("paired", paired), ("clean", clean))}
    assert len(err["paired"]) > 30 * 25 and len(err["clean"]) > 300
    assert np.max(err["paired"]) < max(1.5 * np.percentile(err["clean"], 99), 0.01)


def test_a_robot_clock_stepped_back_gives_no_shoulder_of_the_wrong_moment():
    """The robot's clock steps back 0.5 s from 40 s to 45 s while its samples keep coming on
    time among the IMU's (chaos run 54, seed 2: the clock jump's samples were paired with the
    IMU 0.5 s earlier and a proper cycle judged compensatory). Such a sample may show the
    moment of its stamp or of its arrival: it gets either the shoulder of its arrival (within
    the normal error of the truth then) or none and ``robot_backlog``, never the shoulder of
    its stamp."""
    import dataclasses

    from tracking.hal import RobotSample
    from tracking.inertial.tracker import make_inertial_tracker
    from tracking.sim.analytic_arm import synthetic_session

    info, samples, truth = synthetic_session(60.0, seed=3, gyro_noise=0.005, acc_noise=0.05, pos_noise=0.002)
    shift = 0.5
    fed = [dataclasses.replace(s, t=s.t - shift) if isinstance(s, RobotSample) and 40.0 <= s.t < 45.0 else s
           for s in samples]
    tracker = make_inertial_tracker(info)
    pairs = [(s, st) for s in fed if (st := tracker.push(s)) is not None and isinstance(s, RobotSample)]
    moved = [(s.t + shift, st) for s, st in pairs if 40.0 - shift <= s.t < 45.0 - shift]
    clean = [(s.t, st) for s, st in pairs if 25.0 < s.t < 39.5 and st.shoulder is not None]
    assert len(moved) > 50 and len(clean) > 300

    def errors(rows):
        t = np.array([t for t, _ in rows])
        j = np.searchsorted(truth["t_robot"], t - 1e-9)
        return M.position_error(np.array([st.shoulder for _, st in rows]), truth["shoulder"][j])

    normal = np.percentile(errors(clean), 99)
    with_shoulder = [(t, st) for t, st in moved if st.shoulder is not None]
    assert all("robot_backlog" in st.flags for _, st in moved if st.shoulder is None)
    if with_shoulder:
        assert errors(with_shoulder).max() < max(1.5 * normal, 0.01)

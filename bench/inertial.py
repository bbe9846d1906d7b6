"""Speed figures of the inertial-robotic tracker for ``python main.py bench``.

- ``heading_update_ms``: one heading update over a 20-s window, both grids of Eq. 6-7
  (the published two-step update) including the window's signal processing (Eq. 1-2, the
  low-pass filters, the second derivative, the cost sums), median over repeats;
  ``heading_update_ms_default``: the same for the default (closed-form) update.
- ``tracker_x_realtime``: the whole online default tracker (VQF per IMU sample, buffers,
  the heading updates, one TrackingState per robot sample) over pre-built samples of the
  virtual patient: sensor seconds per wall-clock second, best of three runs (one with
  ``--quick``); ``tracker_x_realtime_cpu``: the same in the process's CPU time (on a shared
  machine the wall clock counts other jobs' time too). ``tracker_us_per_imu_sample``,
  ``tracker_us_per_robot_sample``: the same session's time per sample of each stream (the
  stream guard included; the IMU samples' VQF updates run in one batch at the next robot
  sample, so they count there), and of the robot's the rope-slack test
  (``tracker_slack_us_per_robot_sample``) and the heading updates amortised
  (``tracker_heading_us_per_robot_sample``). These are wall clock (a CPU clock costs ~4 us a
  reading under load, more than what it would time); on a shared machine read instead
  ``tracker_cpu_us_per_robot_sample``: the session's CPU time split by a sampling profile in
  CPU time (SIGPROF every 0.5 ms; each sample goes to the innermost of the tracker's parts on
  the stack: the stream guard, the IMU intake and batch, the rope-slack test with its x_A,
  the rest test with the hinge reference, the heading updates, the state, the rest of the
  robot sample's path), us of CPU per robot sample each (the IMU samples' own work included:
  per robot sample is per 1/25 s of session).
"""
from __future__ import annotations

import sys
import time

import numpy as np


def _session(duration: float):
    try:
        from tracking.sources.registry import open_simulated

        src = open_simulated("end-effector", "S1", "paper", seed=0, duration=duration)
        return src.info, list(src)
    except Exception:  # the virtual patient unavailable: the analytic arm
        from tracking.sim.analytic_arm import synthetic_session

        info, samples, _ = synthetic_session(duration, gyro_bias=(0.005, -0.004, 0.006), gyro_noise=0.005,
                                             acc_noise=0.05, pos_noise=0.003)
        return info, samples


def _per_sample_us(info, samples) -> dict:
    """Where a session's tracker time goes, us per sample (a second pass, each push timed):
    the IMU samples, the robot samples, and of these the rope-slack test and the heading
    updates (amortised over the robot samples)."""
    from tracking.hal import ImuSample
    from tracking.inertial.tracker import make_inertial_tracker

    tr = make_inertial_tracker(info)
    clock = time.perf_counter
    spent = {"imu": 0.0, "robot": 0.0, "slack": 0.0, "heading": 0.0}

    def timed(name: str, inner):
        def call(*args):
            t0 = clock()
            out = inner(*args)
            spent[name] += clock() - t0
            return out
        return call

    tr.slack.check = timed("slack", tr.slack.check)  # instance attributes shadow the methods
    tr._update_heading = timed("heading", tr._update_heading)
    n_imu = 0
    for s in samples:
        t0 = clock()
        tr.push(s)
        if isinstance(s, ImuSample):
            spent["imu"] += clock() - t0
            n_imu += 1
        else:
            spent["robot"] += clock() - t0
    n_rob = max(len(samples) - n_imu, 1)
    return {"tracker_us_per_imu_sample": round(1e6 * spent["imu"] / max(n_imu, 1), 2),
            "tracker_us_per_robot_sample": round(1e6 * spent["robot"] / n_rob, 2),
            "tracker_slack_us_per_robot_sample": round(1e6 * spent["slack"] / n_rob, 2),
            "tracker_heading_us_per_robot_sample": round(1e6 * spent["heading"] / n_rob, 2)}


def _cpu_split(info, samples) -> dict:
    """``tracker_cpu_us_per_robot_sample``: {part: us of CPU per robot sample} of one run
    (see the module docstring), from a SIGPROF sampling profile (POSIX; {} elsewhere)."""
    import signal

    from tracking.hal import RobotSample
    from tracking.inertial.rest import RestState
    from tracking.inertial.slack import InertialSlack
    from tracking.inertial.tracker import InertialTracker, make_inertial_tracker
    from tracking.stream_guard import StreamGuard

    if sys.platform == "win32":  # no SIGPROF
        return {}
    T = InertialTracker
    parts = {StreamGuard.admit.__code__: "guard", T._push_imu.__code__: "imu_intake",
             T._process_imu.__code__: "imu_batch", InertialSlack.check.__code__: "slack",
             T._axis.__code__: "slack", RestState.observe.__code__: "rest",
             T._update_heading.__code__: "heading", T._publish.__code__: "state",
             T.push.__code__: "other"}
    counts = dict.fromkeys(parts.values(), 0)

    def sample(signum, frame):
        while frame is not None:
            part = parts.get(frame.f_code)
            if part is not None:
                counts[part] += 1
                return
            frame = frame.f_back

    tr = make_inertial_tracker(info)
    old = signal.signal(signal.SIGPROF, sample)
    signal.setitimer(signal.ITIMER_PROF, 5e-4, 5e-4)
    c0 = time.process_time()
    try:
        for s in samples:
            tr.push(s)
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0.0, 0.0)
        signal.signal(signal.SIGPROF, old)
    cpu, total = time.process_time() - c0, max(sum(counts.values()), 1)
    n_rob = max(sum(isinstance(s, RobotSample) for s in samples), 1)
    return {k: round(1e6 * cpu * v / total / n_rob, 1) for k, v in counts.items()}


def bench_figures(quick: bool = False) -> dict:
    from tracking.inertial.heading import DEFAULT, PUBLISHED
    from tracking.inertial.tracker import InertialParams, make_inertial_tracker

    duration = 60.0 if quick else 240.0
    info, samples = _session(duration)
    figures = {}

    # the whole tracker, online: best of three (the machine is shared), wall and CPU time
    wall = cpu = float("inf")
    for _ in range(1 if quick else 3):
        tr = make_inertial_tracker(info)
        t0, c0 = time.perf_counter(), time.process_time()
        push = tr.push
        for s in samples:
            push(s)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    figures["tracker_x_realtime"] = round(samples[-1].t / wall, 1)
    figures["tracker_x_realtime_cpu"] = round(samples[-1].t / cpu, 1)
    figures.update(_per_sample_us(info, samples))
    figures["tracker_cpu_us_per_robot_sample"] = _cpu_split(info, samples)

    # one heading update over a full window (data of the run above, 20 s + settling)
    for key, params in (("heading_update_ms", PUBLISHED), ("heading_update_ms_default", DEFAULT)):
        trp = make_inertial_tracker(info, params=InertialParams(heading=params))
        for s in samples:
            if s.t > 40.0:
                break
            trp.push(s)
        t_now = trp.state.t  # the newest robot sample's
        reps = 20 if quick else 100
        times = []
        for _ in range(reps):
            trp.heading.reset()
            trp.heading.t_data_start = 0.0
            t1 = time.perf_counter()
            sig = trp.window_signals(t_now)
            trp.heading.update(t_now, *sig)
            times.append(time.perf_counter() - t1)
        figures[key] = round(1000.0 * float(np.median(times)), 3)
    return figures

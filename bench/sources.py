"""Benchmark figures of the source layer (``python main.py bench``).

lsl_latency_ms_p99: the virtual patient's sensors published over LSL on this machine's
loopback in real time (``publish_realtime``), received by ``LslSource`` and pushed into
the tracker of ``make_tracker(info)``: for every TrackingState, the time from the push of
the sample that made it (its LSL time stamp; the publisher pushes at that time) to the
state's return, 99th percentile, ms, after the first WARM_UP_S of the session. lsl_receive_ms_p99: the same up to the sample
leaving the source (push to pull, merge included), all samples.
record_x_realtime / replay_x_realtime: sensor seconds per wall-clock second of recording
a simulated session to disk and of replaying it.
"""
from __future__ import annotations

import tempfile
import threading
import time
import uuid

import numpy as np

WARM_UP_S = 0.5  # the first half second (connections settling) is not counted


def _lsl_latency(duration: float) -> dict:
    from tracking.sources.lsl import LslSource
    from tracking.sources.lsl_publish import LslPublisher, publish_realtime, timed_samples
    from tracking.sources.registry import open_simulated
    from tracking.state import make_tracker

    sim = open_simulated("end-effector", "S1", "proper", seed=0, duration=duration)
    session = f"bench-{uuid.uuid4().hex[:8]}"
    publisher = LslPublisher(sim.info, session=session)
    first = {}
    for s in sim:
        first.setdefault(s.stream, s)
        if len(first) == 2:
            break
    for s in first.values():
        publisher.declare(s)

    def publish():
        publisher.wait_for_consumers(10.0)
        publish_realtime(timed_samples(sim), publisher, publisher.pylsl.local_clock() + 0.2)
        publisher.close()

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    source = LslSource(source_id=session, timeout=10.0)
    tracker = make_tracker(source.info)
    state_ms, receive_ms = [], []
    for sample in source:
        warm = sample.t >= WARM_UP_S
        if warm:
            receive_ms.append(source.now() - sample.t)
        if tracker.push(sample) is not None and warm:
            state_ms.append(source.now() - sample.t)
    source.close()
    thread.join(10.0)
    state = 1000.0 * np.asarray(state_ms)
    recv = 1000.0 * np.asarray(receive_ms)
    return {
        "lsl_latency_ms_p99": round(float(np.percentile(state, 99)), 2) if len(state) else None,
        "lsl_latency_ms_median": round(float(np.median(state)), 2) if len(state) else None,
        "lsl_receive_ms_p99": round(float(np.percentile(recv, 99)), 2) if len(recv) else None,
        "lsl_samples_received": int(len(recv)),
        "lsl_late_samples": int(source.stats["late"]),
    }


def _record_replay(duration: float) -> dict:
    from tracking.sources.recorder import record
    from tracking.sources.replay import ReplaySource
    from tracking.sources.registry import open_simulated

    sim = open_simulated("end-effector", "S1", "paper", seed=0, duration=duration)
    samples = list(sim)  # time the writing, not the simulation
    span = samples[-1].t - samples[0].t

    class _List:
        info = sim.info

        def __iter__(self):
            return iter(samples)

        def close(self):
            pass

    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        record(_List(), f"{tmp}/rec")
        t_rec = time.perf_counter() - t
        t = time.perf_counter()
        n = sum(1 for _ in ReplaySource(f"{tmp}/rec"))
        t_rep = time.perf_counter() - t
    assert n == len(samples)
    return {"record_x_realtime": round(span / t_rec, 1), "replay_x_realtime": round(span / t_rep, 1)}


def bench_figures(quick: bool = False) -> dict:
    figures = _lsl_latency(5.0 if quick else 20.0)
    figures.update(_record_replay(60.0 if quick else 480.0))
    return figures

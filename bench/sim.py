"""Bench figures of the simulation (first in ``python main.py bench``).

simulate_x_realtime: simulated seconds per wall-clock second for a whole ``paper`` session
(about 8 min): the virtual patient's motion, the IMU (gyroscope + accelerometer with all
default faults) and the cable robot, i.e. the simulated source's construction, one
process, one thread of Python (numpy's small stacked operations do not multithread).
simulate_iterate_x_realtime: the same session's samples yielded in time order (the
per-sample objects a consumer reads), per wall-clock second.
"""
from __future__ import annotations

import time


def bench_figures(quick: bool = False) -> dict:
    from tracking.sources.registry import open_simulated

    duration = 120.0 if quick else None  # quick: the first 2 min of the paper session
    t0 = time.perf_counter()
    source = open_simulated("end-effector", subject="S1", profile="paper", level="rectangle", seed=0,
                            duration=duration)
    t_build = time.perf_counter() - t0
    simulated = float(source.truth.t[-1])
    t0 = time.perf_counter()
    n = sum(1 for _ in source)
    t_iter = time.perf_counter() - t0
    source.close()
    return {
        "simulate_x_realtime": round(simulated / t_build, 1),
        "simulate_session_s": round(simulated, 1),
        "simulate_wall_s": round(t_build, 3),
        "simulate_iterate_x_realtime": round(simulated / t_iter, 1),
        "simulate_samples": n,
    }

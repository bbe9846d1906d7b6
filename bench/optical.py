"""Speed figures of the optical-exoskeleton tracking, for ``python main.py bench``.

optical_frame_ms: detection and pose (both 128x128 frames, the improved pipeline with
forward kinematics and the pose chain), per frame pair, rendering excluded.
optical_x_realtime: the whole online loop at 66.6 Hz (simulation of the patient and the
exoskeleton, TinyRenderer images of both cameras with their noise, tracking), simulated
seconds per wall-clock second, as an online session's source runs (images rendered in the
windows around the markers, ``ExoSimConfig.windowed_render``): r1 rendered in a second
process where a second core is free (``can_fork_worker``); ``optical_render_workers``
says how many render processes it used (1 or 2).
optical_x_realtime_serial: the same loop on one core (``parallel_render=False``). The
``_cpu`` variants divide by this process's CPU time instead, which stays meaningful on a
machine shared with other jobs. ``optical_x_realtime_serial_left`` (and ``_cpu``): the
serial loop with the left arm in the mirrored device.
"""
from __future__ import annotations

import time


def _serial_loop(n: int, arm: str) -> tuple[float, float]:
    """(wall s, CPU s) of the serial online loop over n encoder samples of COMB."""
    from tracking.optical.tracker import make_optical_tracker
    from tracking.sources.registry import open_simulated

    c0, t0 = time.process_time(), time.perf_counter()
    src = open_simulated("exoskeleton-dataset", "COMB", samples=n, seed=0, parallel_render=False,
                         windowed_render=True, arm_side=arm)
    trk = make_optical_tracker(src.info)
    for s in src:
        trk.push(s)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    trk.close()
    src.close()
    return wall, cpu


def bench_figures(quick: bool = False) -> dict:
    from tracking.optical.tracker import make_optical_tracker
    from tracking.sim.fork_worker import can_fork_worker
    from tracking.sources.registry import open_simulated

    n = 100 if quick else 1000  # 15 s of session, so that the start-up (fit, scenes) does not dominate
    kept = 3 * min(n, 400)  # samples kept for optical_frame_ms (memory)
    c0 = time.process_time()
    t0 = time.perf_counter()
    src = open_simulated("exoskeleton-dataset", "COMB", samples=n, seed=0, parallel_render=False, windowed_render=True)
    trk = make_optical_tracker(src.info)
    samples = []
    for s in src:
        trk.push(s)
        if len(samples) < kept:
            samples.append(s)
    loop = time.perf_counter() - t0
    loop_cpu = time.process_time() - c0
    trk.close()
    trk = make_optical_tracker(src.info)
    c1 = time.process_time()
    t1 = time.perf_counter()
    for s in samples:
        trk.push(s)
    track = time.perf_counter() - t1
    track_cpu = time.process_time() - c1
    trk.close()
    src.close()
    duration = n / 66.6
    t2 = time.perf_counter()
    workers = 2 if can_fork_worker() else 1
    src = open_simulated("exoskeleton-dataset", "COMB", samples=n, seed=0, windowed_render=True)
    trk = make_optical_tracker(src.info)
    for s in src:
        trk.push(s)
    loop_default = time.perf_counter() - t2
    trk.close()
    src.close()
    pairs = len(samples) // 3
    left, left_cpu = _serial_loop(n, "left")
    return {"optical_frame_ms": round(1000 * track / pairs, 3), "optical_frame_ms_cpu": round(1000 * track_cpu / pairs, 3),
            "optical_x_realtime": round(duration / loop_default, 2), "optical_render_workers": workers,
            "optical_x_realtime_serial": round(duration / loop, 2),
            "optical_x_realtime_serial_cpu": round(duration / loop_cpu, 2),
            "optical_x_realtime_serial_left": round(duration / left, 2),
            "optical_x_realtime_serial_left_cpu": round(duration / left_cpu, 2)}

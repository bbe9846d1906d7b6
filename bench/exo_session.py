"""Speed of the whole headless exoskeleton session, for ``python main.py bench``.

exo_session_x_realtime: simulated seconds (calibration + play) of ``python main.py play
--headless --device exoskeleton`` per wall-clock second, everything included (the scripted
patient's motion and the exoskeleton's posture, the two cameras' TinyRenderer images with
their noise, the optical tracker, the game, its screenshots, the session files and the
report); ``_cpu`` divides by this process's CPU time instead (meaningful on a shared
machine; a render worker's CPU is not in it). ``exo_session_render_workers``: 2 when r1
was rendered in a forked worker (``tracking.sim.exo_render_worker``), else 1.
"""
from __future__ import annotations

import os
import tempfile
import time


def exo_session_ratio(quick: bool, arm: str = "right") -> tuple[float, float]:
    """(simulated s per wall s, per CPU s of this process) of one headless exoskeleton
    session of the ``arm`` (paper profile, rectangle, S1, seed 0; 30 s of play, 10 s quick)."""
    from game.app import PlayConfig, run_headless

    with tempfile.TemporaryDirectory() as tmp:
        cfg = PlayConfig(profile="paper", duration=10.0 if quick else 30.0, out=os.path.join(tmp, "s"),
                         data_dir=os.path.join(tmp, "d"), headless=True, quiet=True, arm=arm,
                         extra={"device": "exoskeleton"})
        c0, t0 = time.process_time(), time.perf_counter()
        data, _ = run_headless(cfg)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    simulated = (data["calibration_s"] or 0.0) + data["duration_s"]
    return simulated / wall, simulated / cpu


def bench_figures(quick: bool = False) -> dict:
    figures = {}
    for arm, suffix in (("right", ""), ("left", "_left")):
        ratio, ratio_cpu = exo_session_ratio(quick, arm)
        figures[f"exo_session_x_realtime{suffix}"] = round(ratio, 2)
        figures[f"exo_session_x_realtime{suffix}_cpu"] = round(ratio_cpu, 2)
    return figures

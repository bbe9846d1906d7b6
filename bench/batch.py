"""Long sessions and cohort reprocessing: memory that does not grow, work that scales out.

- ``long_session_peak_rss_mb``: peak resident memory (MB) of a 1-h simulated headless
  session (``python main.py play --headless --profile proper --duration 3600 --no-3d``, a
  subprocess measured alone by ``os.wait4``; ``--quick``: 10 min), and
  ``long_session_x_realtime``, its simulated seconds per wall-clock second;
- ``reprocess_x_realtime``: recorded seconds per wall-clock second of ``reprocess`` over 20
  simulated recordings of 120 s (``--quick``: 4 of 30 s) with as many workers as cores
  (a local Dask cluster, timed once it has started and its workers have imported the
  tracker), ``reprocess_x_realtime_1_worker`` the same with one worker, and
  ``reprocess_scaling`` their ratio (each the best of two runs, taken alternately);
  ``reprocess_workers`` the core count used.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # main.py's folder


def _long_session(quick: bool) -> dict:
    duration = 600.0 if quick else 3600.0
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, str(ROOT / "main.py"), "play", "--headless", "--profile", "proper",
               "--duration", str(duration), "--no-3d", "--quiet", "--out", os.path.join(tmp, "s"),
               "--data-dir", os.path.join(tmp, "d")]
        env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)  # this child's own rusage (RUSAGE_CHILDREN is the max of all)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        if proc.returncode != 0:
            raise RuntimeError(f"bench: long session failed ({proc.returncode}): {err[-500:]}")
    return {"long_session_peak_rss_mb": round(usage.ru_maxrss / 1024.0, 1),
            "long_session_x_realtime": round(duration / wall, 1)}


def _recordings(folder: Path, n: int, duration: float) -> list[str]:
    from tracking.sim.source import SimulatedSource
    from tracking.sources.recorder import record
    from tracking.truth.end_effector import write_truth

    out = []
    for i in range(n):
        src = SimulatedSource(f"S{i % 5 + 1}", "paper", seed=i, duration=duration)
        path = folder / f"rec{i:02d}"
        record(src, path, truth_writer=lambda p, s=src: write_truth(s.truth, p))
        out.append(str(path))
    return out


def _reprocess_ratio(recordings: list[str], workers: int, out: Path) -> float:
    from tracking.evaluation.cohort import local_cluster, reprocess_cohort

    with local_cluster(workers) as cluster:
        address = cluster.scheduler_address
        reprocess_cohort(recordings[:workers], out / f"warm{workers}", scheduler=address)  # workers import the tracker
        cohort = reprocess_cohort(recordings, out / f"run{workers}", scheduler=address)
    if cohort["failed"]:
        raise RuntimeError(f"bench: reprocess failed: {cohort['failed'][0]}")
    return cohort["recorded_s"] / cohort["wall_s"]


def _reprocess(quick: bool) -> dict:
    n, duration = (4, 30.0) if quick else (20, 120.0)
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        recordings = _recordings(Path(tmp), n, duration)
        # alternately, twice each, the best of each: a change of the machine's load between
        # two single runs would show as scaling (or its loss)
        one, many = 0.0, 0.0
        for k in range(2):
            one = max(one, _reprocess_ratio(recordings, 1, Path(tmp) / f"{k}"))
            many = max(many, _reprocess_ratio(recordings, cores, Path(tmp) / f"{k}")) if cores > 1 else one
    return {"reprocess_x_realtime": round(many, 1), "reprocess_x_realtime_1_worker": round(one, 1),
            "reprocess_scaling": round(many / one, 2), "reprocess_workers": cores}


def bench_figures(quick: bool = False) -> dict:
    return {**_long_session(quick), **_reprocess(quick)}

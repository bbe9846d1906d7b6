"""Speed of the whole headless exoskeleton session, for ``python main.py bench``.

exo_session_x_realtime: simulated seconds (calibration + play) of ``python main.py play
--headless --device exoskeleton --duration 30`` per wall-clock second of the whole command
as a user runs it, in a process of its own: Python's start and the imports, the scripted
patient's motion and the exoskeleton's posture, the two cameras' TinyRenderer images with
their noise, the optical tracker, the game, its screenshots, the session files and the
report (the report is part of what the user waits for). ``_cpu`` divides by the CPU time
of that process and its render worker instead (meaningful on a shared machine: what the
session costs, whoever else runs). Each arm pays its own start (an in-process
measurement let the second arm reuse the first one's imports). ``--quick``: 10 s of play.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # main.py's folder


def exo_session_ratio(quick: bool, arm: str = "right") -> tuple[float, float]:
    """(simulated s per wall s, per CPU s of the command and its children) of one headless
    exoskeleton session of the ``arm`` (paper profile, rectangle, S1, seed 0; 30 s of
    play, 10 s quick)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "s")
        cmd = [sys.executable, str(ROOT / "main.py"), "play", "--headless", "--device", "exoskeleton",
               "--profile", "paper", "--exercise", "rectangle", "--subject", "S1", "--seed", "0", "--arm", arm,
               "--duration", "10" if quick else "30", "--quiet", "--out", out, "--data-dir", os.path.join(tmp, "d")]
        env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)  # the command's rusage, its reaped render worker included
        wall = time.perf_counter() - t0
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        if os.waitstatus_to_exitcode(status) != 0:
            raise RuntimeError(f"bench: exoskeleton session ({arm} arm) failed: {err[-500:]}")
        data = json.loads(Path(out, "session.json").read_text())
    simulated = (data["calibration_s"] or 0.0) + data["duration_s"]
    return simulated / wall, simulated / (usage.ru_utime + usage.ru_stime)


def bench_figures(quick: bool = False) -> dict:
    figures = {}
    for arm, suffix in (("right", ""), ("left", "_left")):
        ratio, ratio_cpu = exo_session_ratio(quick, arm)
        figures[f"exo_session_x_realtime{suffix}"] = round(ratio, 2)
        figures[f"exo_session_x_realtime{suffix}_cpu"] = round(ratio_cpu, 2)
    return figures

"""Playing a sim chaos run: the headless game as a process of its own (``python main.py
play --headless``) on the simulated patient, the schedule's sensor faults injected with
``--faults``; the command line of the game for every run (``chaos.live`` plays the lsl
runs). A run's folder holds the fault file, the game's session folder (``game/``) and its
stdout/stderr.
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from chaos.output import ERROR_LOG, RunOutput, read_session_file
from chaos.processes import ROOT, child_env, tail, wait_process
from chaos.schedule import RunPlan

SIM_TIMEOUT_S = 900.0       # wall s a simulated session may take before it counts as hung


def play_command(plan: RunPlan, folder: Path, session_id: str | None = None) -> list[str]:
    """The game's command line for ``plan`` in ``folder`` (``session_id``: an lsl run's)."""
    cmd = [sys.executable, str(ROOT / "main.py"), "play", "--headless", "--no-3d", "--quiet",
           "--exercise", plan.level, "--duration", f"{plan.play_s:g}", "--out", str(folder / "game"),
           "--data-dir", str(folder / "data")]
    if session_id is None:
        cmd += ["--subject", plan.subject, "--profile", plan.profile, "--seed", str(plan.patient_seed)]
        if plan.faults:
            cmd += ["--faults", str(folder / "faults.toml")]
    else:
        cmd += ["--source", "lsl", "--lsl-source-id", session_id, "--lsl-timeout", "60"]
    return cmd


def write_schedule(plan: RunPlan, folder: Path) -> None:
    """The run's folder with its fault file (``faults.toml``)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "faults.toml").write_text(plan.fault_file(), encoding="utf-8")


def run_sim(plan: RunPlan, folder: Path, timeout_s: float = SIM_TIMEOUT_S) -> RunOutput:
    """Play a sim run's session to its end (or ``timeout_s`` wall s)."""
    write_schedule(plan, folder)
    t0 = time.monotonic()
    with open(folder / "play.out", "w") as out, open(folder / "play.err", "w") as err:
        proc = subprocess.Popen(play_command(plan, folder), cwd=ROOT, env=child_env(), stdout=out, stderr=err,
                                start_new_session=True)
        timed_out, cpu_s = wait_process(proc, timeout_s)
    session, why = read_session_file(folder / "game")
    return RunOutput(plan.index, plan.kind, plan.play_s, None if timed_out else proc.returncode,
                     tail(folder / "play.err"), timed_out=timed_out, error_log=tail(folder / "game" / ERROR_LOG),
                     session=session, session_error=why,
                     lasting_faults=plan.lasting_faults(),
                     wall_s=time.monotonic() - t0, cpu_s=cpu_s, folder=str(folder))

"""The processes a chaos run starts (the game, the emulators): their environment, waiting
for them with their CPU time, reading their output."""
from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

STDERR_TAIL = 4000  # characters of a process's output kept
ROOT = Path(__file__).resolve().parent.parent


def child_env() -> dict[str, str]:
    """The environment of the game and emulator processes: this checkout's code, no display,
    no audio device."""
    return {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy",
            "PYGAME_HIDE_SUPPORT_PROMPT": "1"}


def exited(proc: subprocess.Popen) -> bool:
    """Whether ``proc`` has ended, without reaping it (``wait_process`` reaps it, for its
    CPU time)."""
    if proc.returncode is not None:
        return True
    try:
        return os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None
    except ChildProcessError:
        return True


def wait_process(proc: subprocess.Popen, timeout_s: float) -> tuple[bool, float]:
    """Wait for ``proc`` (killed after ``timeout_s`` wall s); (timed out, its CPU time s,
    user and system). Reaped with ``os.wait4`` for the CPU time; ``proc.returncode`` is set."""
    deadline = time.monotonic() + timeout_s
    timed_out = False
    while True:
        pid, status, usage = os.wait4(proc.pid, 0 if timed_out else os.WNOHANG)
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return timed_out, usage.ru_utime + usage.ru_stime
        if time.monotonic() > deadline:
            proc.kill()
            timed_out = True
        else:
            time.sleep(0.05)


def tail(path: Path) -> str:
    """The last ``STDERR_TAIL`` characters of a process's output file ("" without one)."""
    return path.read_text(encoding="utf-8", errors="replace")[-STDERR_TAIL:] if path.exists() else ""
